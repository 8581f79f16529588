"""The twin's physics for scenes built in code (no TOML): the illuminance at points and the
prediction at a scene's targets, from :class:`twin.scene.Lamp`, :class:`twin.scene.Target`
and :class:`twin.scene.Scene` (exported as ``twin.Lamp``, ``twin.Target``, ``twin.Scene``).

    import twin
    lamp = twin.Lamp("key", position=(0, -3, 4), aim=(0, 3, -4), intensity_cd=2000.0)
    floor = twin.Target("floor", position=(0, 0, 0), normal=(0, 0, 1))
    twin.predict(twin.Scene((lamp,), (floor,))).lux          # [lx] per target
    twin.illuminance([lamp], [(0, 0, 0), (1, 0, 0)])         # [lx] per point
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from twin.direct import illuminance as direct_illuminance
from twin.direct import pack_lamps
from twin.fidelity import LEVELS, SetGeometry
from twin.geometry import Mesh
from twin.prediction import Prediction
from twin.scene import Lamp, Scene


def illuminance(lamps: Scene | Sequence[Lamp], points: ArrayLike,
                normals: ArrayLike | None = None) -> np.ndarray:
    """Illuminance [lx] (N,) at ``points`` (N, 3) [m] on surfaces of unit ``normals``
    (N, 3) (None: each point faces every lamp, E⊥) from ``lamps`` at their levels — the
    direct Warn model, no occlusion. Given a :class:`Scene`, its ambient illuminance
    [lx] is added.

    Notes
    -----
    E = Σ_l I0_l · output_l · cos^c γ_l · max(N·L_l, 0) · f(d_l) · cone · flaps · doors
    (see :mod:`twin.direct`).
    """
    scene = lamps if isinstance(lamps, Scene) else None
    pack = pack_lamps(tuple(scene.lamps if scene is not None else lamps))
    p = np.asarray(points, float).reshape(-1, 3)
    n = None if normals is None else np.asarray(normals, float).reshape(-1, 3)
    if n is not None and n.shape != p.shape:
        raise ValueError(f"normals must be (N, 3) like the points, got {n.shape}")
    e = direct_illuminance(p, n, pack) if pack.n else np.zeros(len(p))
    if scene is not None:
        e = e + scene.ambient_lux
    return e


def predict(scene: Scene, geometry: SetGeometry | Mesh | None = None, *,
            fidelity: str = "direct", tolerance: float | None = None, samples: int = 64,
            bounces: int | None = 3, seed: int = 0) -> Prediction:
    """What ``scene`` produces at its targets: illuminance [lx] per target, RGB channel and
    lamp, the luminance [cd/m²] each target's viewer sees, and standard errors [lx].

    ``geometry`` the set (a mesh, or a :class:`twin.fidelity.SetGeometry`) that shadows
    and reflects light; ``fidelity`` "direct" | "shadows" | "soft" | "bounce" (with a
    ``tolerance``: the highest level allowed); ``tolerance`` ε in (0, 1): the cheapest model
    that meets it; ``samples`` disc samples per lamp–target pair (soft); ``bounces`` diffuse
    bounces (None: until the rest is below 1 %); ``seed`` of every random sample."""
    from twin.fidelity import predict_at_fidelity
    from twin.prediction import predict as direct

    if fidelity not in LEVELS:
        raise ValueError(f"unknown fidelity level '{fidelity}' ({', '.join(LEVELS)})")
    if geometry is None and fidelity == "direct" and tolerance is None:
        return direct(scene)
    return predict_at_fidelity(scene, geometry, fidelity, samples, bounces, tolerance,
                               seed=seed)
