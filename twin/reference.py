"""A slow, obvious reference for the illuminance kernel (like trimesh's reference ray caster).

Lamp by lamp, every lamp–target pair, every factor of the model written out as in the
docstring of :mod:`twin.direct` with the pure functions of :mod:`twin.lamp`, with no
culling and no feature selection. Tests compare the fast kernel to it on random scenes.
"""

from __future__ import annotations

import numpy as np

from twin import lamp as warn
from twin.direct import D2_FLOOR
from twin.photometry.table import relative_intensity
from twin.photometry.tilt import tilt_multiplier
from twin.scene import Lamp
from twin.vec import dot, unit


def reference_contributions(points: np.ndarray, normals: np.ndarray | None,
                            lamps: tuple[Lamp, ...] | list[Lamp]) -> np.ndarray:
    """(T, L) illuminance [lx] per unit output: the same quantity as
    :func:`twin.direct.unit_contributions`, computed the obvious way."""
    p = np.asarray(points, float)
    out = np.zeros((len(p), len(lamps)))
    for k, lp in enumerate(lamps):
        frame = lp.frame()
        d = p - np.asarray(lp.position, float)  # lamp → target [m]
        d2 = dot(d, d)
        at_lamp = d2 < D2_FLOOR
        d = np.where(at_lamp[:, None], frame[2] * np.sqrt(D2_FLOOR), d)
        d2 = np.maximum(d2, D2_FLOOR)
        to_target = unit(d)
        cos_g = np.clip(to_target @ frame[2], -1.0, 1.0)
        cos_i = 1.0 if normals is None else np.clip(-dot(np.asarray(normals, float),
                                                         to_target), 0.0, 1.0)
        local = d @ frame.T  # lamp-frame x, y, z [m]
        x, y, z = local[:, 0], local[:, 1], local[:, 2]
        if lp.photometry is None:
            shape = warn.warn_factor(cos_g, lp.concentration)
        else:  # the measured table toward the lamp-frame direction (twin.photometry.table)
            shape = relative_intensity(lp.photometry, x, y, z)
        e = lp.intensity_cd * tilt_multiplier(lp.tilt_factors, lp.aim) * shape * cos_i
        e = e * warn.attenuation_factor(d2, lp.attenuation, lp.radius_m)
        if lp.cone is not None:
            e = e * warn.cone_factor(cos_g, lp.cone, lp.cone_soft)
        if lp.flaps is not None:
            e = e * warn.flap_factor(x, y, z, np.array(lp.flaps.limits()), lp.flaps.soft_m)
        if lp.doors is not None:
            ax, ay = np.arctan2(x, z), np.arctan2(y, z)
            lim, w = warn.open_doors(lp.doors.limits()), lp.doors.soft  # ±π: no door
            e = e * warn.inside(ax, lim[0], lim[1], w) * warn.inside(ay, lim[2], lim[3], w)
        out[:, k] = e
    return out
