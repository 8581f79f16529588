"""twin: the physics of the lamp rig (Warn lamps in the Hearn & Baker model) and planning.

Pure data and pure functions; nothing here talks to devices or reads files. For scenes built
in code: :class:`Lamp`, :class:`Target`, :class:`Scene` (frozen dataclasses, SI units and
radians), :func:`illuminance` [lx] at points and :func:`predict` at a scene's targets
(:mod:`twin.api`). The submodules load when first used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from twin.api import illuminance, predict
    from twin.fidelity import SetGeometry
    from twin.geometry import Mesh
    from twin.prediction import Prediction
    from twin.scene import Doors, Flaps, Lamp, LampSetting, Material, Scene, Target

#: exported name → the module that defines it (imported on first use, so that importing
#: twin alone loads no kernel)
EXPORTS = {
    "Lamp": "twin.scene", "Target": "twin.scene", "Scene": "twin.scene",
    "Material": "twin.scene", "Doors": "twin.scene", "Flaps": "twin.scene",
    "LampSetting": "twin.scene", "Mesh": "twin.geometry", "SetGeometry": "twin.fidelity",
    "Prediction": "twin.prediction", "illuminance": "twin.api", "predict": "twin.api",
}

__all__ = ["Doors", "Flaps", "Lamp", "LampSetting", "Material", "Mesh", "Prediction", "Scene",
           "SetGeometry", "Target", "illuminance", "predict"]


def __getattr__(name: str) -> Any:
    if name in EXPORTS:
        return getattr(importlib.import_module(EXPORTS[name]), name)
    raise AttributeError(f"module 'twin' has no attribute '{name}'")
