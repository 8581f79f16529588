"""Ray casting against set geometry: one interface (:mod:`twin.raycast.base`), a fast Embree
caster (:mod:`twin.raycast.embree`) and a slow, obvious numpy reference
(:mod:`twin.raycast.numpy_ref`). Use :func:`make_caster` to get one."""

from twin.raycast.base import Hits, RayCaster, make_caster

__all__ = ["Hits", "RayCaster", "make_caster"]
