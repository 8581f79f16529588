"""Dimmer curves: level [0..1] → relative light output [1], and back.

Notes
-----
"linear": output = level. "square" (square law): output = level². "table": a user table of
(level, output) points interpolated with a monotone piecewise-cubic Hermite interpolant
(PCHIP, Fritsch & Carlson 1980), which never overshoots a monotone table.
Every kind may carry an ``exponent`` γ (default 1): output = base(level)^γ, the form a
calibration fits when a dimmer is not the curve it claims to be (docs/calibration.md).
The inverse returns the smallest level that reaches a wanted output (bisection on the
monotone curve), so a plateau in the table maps to its lowest level.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from scipy.interpolate import PchipInterpolator


@dataclass(frozen=True)
class DimmerCurve:
    """Map from dimmer level [0..1] to relative light output [0..1 of I0].

    ``kind`` is "linear", "square" or "table"; a table gives strictly increasing
    ``levels`` from 0 to 1 and non-decreasing ``outputs``, interpolated monotonically (PCHIP).
    ``exponent`` γ > 0 [1] bends any of them: output = curve(level)^γ (1: as the kind says).
    """

    kind: Literal["linear", "square", "table"] = "linear"
    levels: tuple[float, ...] = ()
    outputs: tuple[float, ...] = ()
    exponent: float = 1.0

    def output(self, level: float | np.ndarray) -> np.ndarray:
        """Relative output [1] at ``level`` [1]."""
        return output(self, level)

    def level_for(self, output: float | np.ndarray) -> np.ndarray:
        """The smallest level [1] whose output [1] reaches ``output`` (clipped to range)."""
        return level_for(self, output)


@lru_cache(maxsize=256)
def _pchip(levels: tuple[float, ...], outputs: tuple[float, ...]) -> PchipInterpolator:
    from scipy.interpolate import PchipInterpolator  # here: scipy.interpolate costs ~0.3 s

    return PchipInterpolator(np.array(levels), np.array(outputs), extrapolate=False)


def output(curve: DimmerCurve, level: float | np.ndarray) -> np.ndarray:
    """Relative output [1] of ``curve`` at ``level`` [1] (clipped to [0, 1]), raised to the
    curve's ``exponent``."""
    base = _base_output(curve, level)
    if curve.exponent == 1.0:
        return base
    return np.power(base, curve.exponent)


def _base_output(curve: DimmerCurve, level: float | np.ndarray) -> np.ndarray:
    lv = np.clip(np.asarray(level, float), 0.0, 1.0)
    if curve.kind == "linear":
        return lv
    if curve.kind == "square":
        return lv * lv
    out = _pchip(curve.levels, curve.outputs)(lv)
    return np.clip(out, min(curve.outputs), max(curve.outputs))


def max_output(curve: DimmerCurve) -> float:
    """Relative output [1] at level 1."""
    return float(output(curve, 1.0))


def level_for(curve: DimmerCurve, wanted: float | np.ndarray) -> np.ndarray:
    """Smallest level [1] whose output reaches ``wanted`` [1]; clipped to the curve's range."""
    w = np.asarray(wanted, float)
    if curve.exponent != 1.0:
        w = np.power(np.clip(w, 0.0, None), 1.0 / curve.exponent)
    if curve.kind == "linear":
        return np.clip(w, 0.0, 1.0)
    if curve.kind == "square":
        return np.sqrt(np.clip(w, 0.0, 1.0))
    lo = np.zeros_like(w)
    hi = np.ones_like(w)
    w = np.clip(w, _base_output(curve, 0.0), _base_output(curve, 1.0))
    for _ in range(60):  # 2^-60: below float64 resolution of [0, 1]
        mid = 0.5 * (lo + hi)
        reach = _base_output(curve, mid) >= w
        hi = np.where(reach, mid, hi)
        lo = np.where(reach, lo, mid)
    return np.where(_base_output(curve, 0.0) >= w, 0.0, hi)
