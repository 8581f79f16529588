"""Briefs with a known exact answer: a nonsingular 3×3 system solved independently."""

from __future__ import annotations

import numpy as np
import pytest

from tests.plan.plan_analytic import point_lux
from twin.plan import Brief, LampFreedom, LuxWish, plan
from twin.scene import DimmerCurve, Lamp, Scene, Target

LAMPS = [((0.0, 0.0, 3.0), 2000.0), ((3.0, 0.0, 3.5), 3000.0), ((0.0, 3.0, 4.0), 2500.0)]
TARGETS = [(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0)]


def system(c: float) -> np.ndarray:
    """M[i, j]: lux at target i per unit output of lamp j, from E = I0 cos^c ψ cos θ / d²."""
    return np.array([[point_lux(i0, p, t, c=c) for p, i0 in LAMPS] for t in TARGETS])


@pytest.mark.parametrize("c,curve", [(0.0, "linear"), (3.0, "square")])
def test_three_lamps_three_targets(c, curve):
    M = system(c)
    o_true = np.array([0.62, 0.35, 0.8])  # inside the device limits (0, 1)
    wish = M @ o_true
    lamps = tuple(Lamp(name=f"L{j}", position=p, aim=(0.0, 0.0, -1.0), intensity_cd=i0,
                       concentration=c, dimmer=DimmerCurve(kind=curve), level=0.5)
                  for j, (p, i0) in enumerate(LAMPS))
    targets = tuple(Target(name=f"T{i}", position=t) for i, t in enumerate(TARGETS))
    brief = Brief(wishes=tuple(LuxWish(f"T{i}", float(w)) for i, w in enumerate(wish)),
                  lamps=tuple(LampFreedom(lp.name) for lp in lamps))
    res = plan(Scene(lamps, targets), brief)
    assert res.success and res.status == 0
    np.testing.assert_allclose(res.prediction.lux, wish, rtol=0.005)
    np.testing.assert_allclose(res.outputs, o_true, rtol=1e-3)
    levels = np.array([res.settings[f"L{j}"].level for j in range(3)])
    expect = o_true if curve == "linear" else np.sqrt(o_true)  # square law: o = level²
    np.testing.assert_allclose(levels, expect, atol=1e-4)
    # snapped to the 16-bit default dimmer step
    np.testing.assert_allclose(levels * 65535, np.round(levels * 65535), atol=1e-6)


def test_same_brief_same_settings():
    M = system(0.0)
    wish = M @ np.array([0.3, 0.5, 0.7])
    lamps = tuple(Lamp(name=f"L{j}", position=p, aim=(0.0, 0.0, -1.0), intensity_cd=i0,
                       concentration=0.0) for j, (p, i0) in enumerate(LAMPS))
    targets = tuple(Target(name=f"T{i}", position=t) for i, t in enumerate(TARGETS))
    brief = Brief(wishes=tuple(LuxWish(f"T{i}", float(w)) for i, w in enumerate(wish)),
                  lamps=tuple(LampFreedom(lp.name) for lp in lamps))
    a, b = plan(Scene(lamps, targets), brief), plan(Scene(lamps, targets), brief)
    assert a.settings == b.settings
    np.testing.assert_array_equal(a.prediction.lux, b.prediction.lux)
