"""A photometric lamp's light as a function of its aim: what the planner's pan/tilt knobs
(:mod:`twin.plan.aim`) need beyond the Warn lobe.

For a lamp with a measured table, the light at a probe in the direction u (unit, from the
lamp) under the aim a is the lamp's isotropic light (:func:`bare_lamp`: the table and the
tilt data taken out, I = ``intensity_cd`` in every direction) times

    T(a) = rel(F(a) u) · f(τ(a)),

rel the table's I / I_peak (:func:`twin.photometry.table.relative_intensity`) in the lamp
frame F(a) (rows x, y, z = a; :func:`twin.vec.lamp_frame` with the lamp's ``up``, as every
other part of the twin builds it) and f the IES tilt factor at the aim
(:mod:`twin.photometry.tilt`). A Warn lamp without tilt data has T = 1.

Notes
-----
∂T/∂θ along an aim derivative ∂a/∂θ (θ = pan or tilt) by central differences on the unit
sphere: (T(â(h)) − T(â(−h)))/2h with â(h) = unit(a + h ∂a/∂θ), whose derivative at 0 is
∂a/∂θ (∂a/∂θ ⊥ a for a unit aim). T is smooth inside a table cell, so the error is O(h²);
with h = 1e-5 rad the rounding error is ~1e-11 of T. Within h of a cell edge of the
piecewise-bilinear table (or of the tilt table's knots) it gives the mean of the two
one-sided slopes. The frame itself turns abruptly where the aim passes ``up`` (the
fall-back axis of lamp_frame): an asymmetric table's derivative is not meaningful there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from twin.photometry.table import relative_intensity
from twin.photometry.tilt import tilt_multiplier
from twin.scene import Lamp
from twin.vec import lamp_frame

#: central-difference step on the unit sphere [rad]
STEP_RAD = 1e-5


def has_aimed_terms(lamp: Lamp) -> bool:
    """True when the lamp's light depends on its aim beyond the Warn lobe (a table, or
    tilt data)."""
    return lamp.photometry is not None or lamp.tilt_factors is not None


def bare_lamp(lamp: Lamp) -> Lamp:
    """``lamp`` without its table and tilt data (an isotropic lamp of ``intensity_cd`` when
    its concentration is 0, as a table lamp's is)."""
    return replace(lamp, photometry=None, tilt_factors=None)


def table_term(lamp: Lamp, u: np.ndarray, aim: np.ndarray) -> np.ndarray:
    """T(a) [1] (module docstring) toward the unit directions ``u`` (P, 3)."""
    a = np.asarray(aim, float)
    f = tilt_multiplier(lamp.tilt_factors, a)
    if lamp.photometry is None:
        return np.full(len(u), f)
    fr = lamp_frame(a, np.asarray(lamp.up, float))
    local = u @ fr.T
    return f * relative_intensity(lamp.photometry, local[:, 0], local[:, 1], local[:, 2])


def table_term_derivatives(lamp: Lamp, u: np.ndarray, aim: np.ndarray,
                           daims: Sequence[np.ndarray]) -> list[np.ndarray]:
    """∂T/∂θ (P,) for each aim derivative ∂a/∂θ in ``daims`` (module Notes)."""
    a = np.asarray(aim, float)
    out = []
    for da in daims:
        plus = a + STEP_RAD * np.asarray(da, float)
        minus = a - STEP_RAD * np.asarray(da, float)
        out.append((table_term(lamp, u, plus / np.linalg.norm(plus))
                    - table_term(lamp, u, minus / np.linalg.norm(minus))) / (2 * STEP_RAD))
    return out
