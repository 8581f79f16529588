"""The IES LM-63 tilt factor of a lamp as it is aimed now.

An IES file with ``TILT=INCLUDE`` (or a tilt file) lists multiplying factors against the
luminaire's tilt angle: the angle [°] between its photometric nadir (γ = 0, the lamp's aim)
and straight down, the position it was measured in. The factor belongs to the lamp's current
aim, not to the aim of the config: a moving light's pan and tilt (:mod:`twin.yoke`), the
planner's aim knobs (:mod:`twin.plan.aim`) and the calibration's aim fit all change it. So
:func:`twin.direct.pack_lamps` and :mod:`twin.reference` evaluate it from the aim of each lamp
they are given (``Lamp.tilt_factors``), and the planner's aim columns multiply it in with
its derivative.

Notes
-----
τ = acos(−a_z) [°] for the unit aim a (world +z up): 0 aimed straight down, 90 horizontal,
180 straight up. f(τ) is linear between the file's angles and held at its end values beyond
them (LM-63 gives no rule there). The file's lamp-to-luminaire geometry (1 vertical lamp;
2 and 3 horizontal lamps) is read but does not change τ: LM-63 indexes the factors by the
luminaire's tilt in every case.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: (angles [°], factors [1]) as a lamp carries them (hashable tuples), or None
TiltFactors = tuple[tuple[float, ...], tuple[float, ...]]


def tilt_angle_deg(aim: Sequence[float] | np.ndarray) -> float:
    """τ [°] of the aim ``aim`` (any length, world +z up): its angle from straight down."""
    a = np.asarray(aim, float)
    n = float(np.linalg.norm(a))
    down = -a[2] / n if n > 0 else 1.0
    return math.degrees(math.acos(min(1.0, max(-1.0, down))))


def tilt_multiplier(factors: TiltFactors | None, aim: Sequence[float] | np.ndarray) -> float:
    """f(τ) [1] for a lamp aimed along ``aim`` (1 without tilt data)."""
    if factors is None:
        return 1.0
    ang, fac = factors
    return float(np.interp(tilt_angle_deg(aim), ang, fac))


def as_tilt_factors(tilt: tuple[np.ndarray, np.ndarray] | None) -> TiltFactors | None:
    """A file's tilt arrays (:attr:`Measured.tilt`) as the tuples a :class:`Lamp` holds."""
    if tilt is None:
        return None
    return (tuple(float(v) for v in tilt[0]), tuple(float(v) for v in tilt[1]))
