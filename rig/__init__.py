"""rig: the lamp-rig controller, its configuration and its command line.

The Python front door (:mod:`rig.api`; the README's "Python API"):

    import rig
    cfg = rig.load("configs/studio.toml")
    p = rig.predict(cfg)                 # p.as_dict(): what `rig predict --json` prints
    r = rig.plan(cfg)                    # r.settings: a rig.Settings
    rig.render(cfg, camera="main", settings=r.settings).save("preview.png")
    rig.grid_map(cfg, surface="stage", settings=r.settings).save("stage.png")

The submodules load when first used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rig.api import grid_map, load, plan, predict, render
    from rig.config import Config
    from rig.errors import ConfigError, ConfigWarning, RigError
    from rig.results import Mapped, Planned, Predicted, Rendered
    from rig.settings import Settings

#: exported name → the module that defines it (imported on first use, so that `rig` starts
#: without loading the twin's kernels before it has checked LAMPRIG_NATIVE)
EXPORTS = {
    "load": "rig.api", "predict": "rig.api", "plan": "rig.api", "render": "rig.api",
    "grid_map": "rig.api", "Config": "rig.config", "Settings": "rig.settings",
    "ConfigError": "rig.errors", "ConfigWarning": "rig.errors", "RigError": "rig.errors",
    "Predicted": "rig.results", "Planned": "rig.results", "Rendered": "rig.results",
    "Mapped": "rig.results",
}

__all__ = ["Config", "ConfigError", "ConfigWarning", "Mapped", "Planned", "Predicted", "Rendered",
           "RigError", "Settings", "grid_map", "load", "plan", "predict", "render"]


def __getattr__(name: str) -> Any:
    if name in EXPORTS:
        return getattr(importlib.import_module(EXPORTS[name]), name)
    raise AttributeError(f"module 'rig' has no attribute '{name}'")
