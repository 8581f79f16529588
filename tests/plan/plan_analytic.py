"""The analytic point-source formula, written out (used by the planner tests)."""

from __future__ import annotations

import numpy as np


def point_lux(i0: float, lamp: tuple, target: tuple, normal=(0.0, 0.0, 1.0), c: float = 0.0,
              aim=(0.0, 0.0, -1.0)) -> float:
    """E = I0 cos^c(ψ) cos(θ) / d² [lx] for a Warn lamp at ``lamp`` aimed along ``aim``."""
    v = np.subtract(target, lamp).astype(float)
    d = float(np.linalg.norm(v))
    cos_t = max(0.0, float(-np.dot(v, normal)) / d / float(np.linalg.norm(normal)))
    cos_p = float(np.dot(v, aim)) / d / float(np.linalg.norm(aim))
    return i0 * max(cos_p, 0.0) ** c * cos_t / d**2
