"""Ray casting against set geometry: one interface (:mod:`twin.raycast.base`), a fast Embree
caster (:mod:`twin.raycast.embree`) and a slow, obvious numpy reference
(:mod:`twin.raycast.numpy_ref`), registered by name in :data:`CASTERS` and imported when
first asked for. Use :func:`make_caster` to get one."""

from __future__ import annotations

import importlib

from twin.geometry import Mesh
from twin.raycast.base import Hits, RayCaster

#: caster kind → "module:class", imported on first use ("auto": the first that imports)
CASTERS = {"embree": "twin.raycast.embree:EmbreeCaster",
           "numpy": "twin.raycast.numpy_ref:NumpyCaster"}


def make_caster(mesh: Mesh, kind: str = "auto") -> RayCaster:
    """A caster for ``mesh``: "embree", "numpy" (the reference) or "auto" (Embree when
    embreex imports, else numpy)."""
    if kind != "auto" and kind not in CASTERS:
        raise ValueError(f"unknown caster kind '{kind}' ({', '.join(CASTERS)}, auto)")
    for name in (CASTERS if kind == "auto" else (kind,)):
        modname, cls = CASTERS[name].split(":")
        try:
            mod = importlib.import_module(modname)
        except ImportError:
            if kind != "auto":
                raise
            continue
        return getattr(mod, cls)(mesh)
    raise ImportError("no ray caster imports")


__all__ = ["CASTERS", "Hits", "RayCaster", "make_caster"]
