"""Ratio, band, spill, uniformity, cylindrical, budget and tie-break wishes, hand-checked.

Lamps here are bare bulbs (c = 0) at height 3 m over targets on the floor, so every number
follows from E = I h / (h² + r²)^(3/2): directly below a 2000 cd lamp 2000/9 = 222.2 lx,
at r = 4 m 2000·3/125 = 48 lx, at r = 1 m 2000·3/10^1.5 = 189.74 lx.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.plan.plan_analytic import point_lux
from twin.plan import (
    Band,
    Brief,
    Budget,
    LampFreedom,
    LuxWish,
    Ratio,
    Spill,
    Uniformity,
    plan,
)
from twin.scene import Lamp, Scene, Target

A_DOWN, A_CROSS = 2000 / 9, 2000 * 3 / 125


def bulb(name, pos, i0=2000.0, level=0.5):
    return Lamp(name=name, position=pos, aim=(0.0, 0.0, -1.0), intensity_cd=i0,
                concentration=0.0, level=level)


def two_by_two(*wishes, ambient=0.0, **kw):
    lamps = (bulb("A", (0.0, 0.0, 3.0)), bulb("B", (4.0, 0.0, 3.0)))
    targets = (Target("T1", (0.0, 0.0, 0.0)), Target("T2", (4.0, 0.0, 0.0)))
    brief = Brief(wishes=wishes, lamps=(LampFreedom("A"), LampFreedom("B")), **kw)
    return plan(Scene(lamps, targets, ambient_lux=ambient), brief)


def by_target(res, name):
    return float(res.prediction.lux[res.prediction.target_names.index(name)])


@pytest.mark.parametrize("hard", [False, True])
def test_ratio_two_to_one(hard):
    res = two_by_two(LuxWish("T1", 180.0), Ratio("T1", "T2", 2.0, hard=hard))
    assert res.success
    assert by_target(res, "T1") == pytest.approx(180.0, rel=0.005)
    assert by_target(res, "T2") == pytest.approx(90.0, rel=0.005)
    o = np.linalg.solve([[A_DOWN, A_CROSS], [A_CROSS, A_DOWN]], [180.0, 90.0])
    np.testing.assert_allclose(res.outputs, o, rtol=1e-3)


def test_uniformity_binds_at_u0():
    # E1 = 200 wished; U0 = min/mean ≥ 0.9 makes E2 ≥ 0.9·(200 + E2)/2 → E2 ≥ 180/1.1;
    # least total output puts E2 on that bound.
    res = two_by_two(LuxWish("T1", 200.0), Uniformity("floor", ("T1", "T2"), 0.9))
    assert res.success
    assert by_target(res, "T1") == pytest.approx(200.0, rel=0.005)
    assert by_target(res, "T2") == pytest.approx(180.0 / 1.1, rel=0.005)


def one_lamp(*wishes, ambient=0.0):
    lamps = (bulb("key", (0.0, 0.0, 3.0)),)
    targets = (Target("T1", (0.0, 0.0, 0.0)), Target("T2", (1.0, 0.0, 0.0)),
               Target("T3", (0.0, 1.5, 0.0)))
    return plan(Scene(lamps, targets, ambient_lux=ambient),
                Brief(wishes=wishes, lamps=(LampFreedom("key"),)))


def test_band_limits_the_neighbour():
    e2 = point_lux(2000.0, (0, 0, 3), (1, 0, 0))  # 189.74 lx per unit output
    assert e2 == pytest.approx(189.737, rel=1e-4)
    res = one_lamp(LuxWish("T1", 200.0), Band("T2", lux_min=100.0, lux_max=150.0))
    assert by_target(res, "T2") == pytest.approx(150.0, rel=0.005)
    assert by_target(res, "T1") == pytest.approx(A_DOWN * 150.0 / e2, rel=0.005)  # 175.7
    assert not res.success and res.status == 1
    assert "24.3 lux short on 'T1'" in res.message


def test_band_met_inside():
    res = one_lamp(LuxWish("T1", 150.0), Band("T2", lux_min=100.0, lux_max=150.0))
    assert res.success
    assert by_target(res, "T1") == pytest.approx(150.0, rel=0.005)


def test_spill_group():
    e2 = point_lux(2000.0, (0, 0, 3), (1, 0, 0))
    res = one_lamp(LuxWish("T1", 200.0), Spill("audience", ("T2", "T3"), 120.0))
    assert max(by_target(res, "T2"), by_target(res, "T3")) <= 120.0 * 1.001
    assert by_target(res, "T1") == pytest.approx(A_DOWN * 120.0 / e2, rel=0.005)  # 140.5


def test_spill_below_ambient_is_reported():
    res = one_lamp(LuxWish("T1", 200.0), Spill("cyc", ("T2",), 30.0), ambient=50.0)
    assert not res.success and res.status == 2
    assert res.outputs[0] == pytest.approx(0.0, abs=1e-9)
    assert "ambient 50.0 lx alone is 20.0 lux over on 'T2'" in res.message


def test_lamp_at_full_still_short():
    lamps = (bulb("key", (0.0, 0.0, 3.0), i0=900.0),)  # 100 lx at full on the face
    res = plan(Scene(lamps, (Target("face", (0.0, 0.0, 0.0)),)),
               Brief(wishes=(LuxWish("face", 220.0),), lamps=(LampFreedom("key"),)))
    assert not res.success
    assert res.settings["key"].level == 1.0
    assert "key at 100% still 120.0 lux short on 'face'" in res.message
    assert "key at 100%" in res.binding


def test_cylindrical():
    lamp = Lamp(name="L", position=(3.0, 0.0, 2.0), aim=(-1.0, 0.0, 0.0), intensity_cd=1000.0,
                concentration=0.0)
    t = Target("head", (0.0, 0.0, 1.0))
    # independent: mean vertical illuminance over 3600 horizontal directions
    phis = np.arange(3600) * 2 * math.pi / 3600
    per_unit = np.mean([point_lux(1000.0, (3, 0, 2), (0, 0, 1), (math.cos(p), math.sin(p), 0))
                        for p in phis])
    assert per_unit == pytest.approx(1000 * (3 / math.sqrt(10)) / 10 / math.pi, rel=1e-4)
    res = plan(Scene((lamp,), (t,)), Brief(wishes=(LuxWish("head", 10.0, "cylindrical"),),
                                           lamps=(LampFreedom("L"),)))
    assert res.success
    assert res.wishes[0].predicted == pytest.approx(10.0, rel=0.005)
    assert res.outputs[0] == pytest.approx(10.0 / per_unit, rel=1e-3)


def test_identical_lamps_split_evenly_and_least_total_output():
    t = (Target("T", (0.0, 0.0, 0.0)),)
    same = (bulb("a", (0.0, 0.0, 3.0), 1000.0), bulb("b", (0.0, 0.0, 3.0), 1000.0))
    br = Brief(wishes=(LuxWish("T", 100.0),), lamps=(LampFreedom("a"), LampFreedom("b")))
    res = plan(Scene(same, t), br)
    np.testing.assert_allclose(res.outputs, [0.45, 0.45], atol=1e-4)
    # a lamp twice as bright at the same place: least total output uses it alone
    pair = (bulb("a", (0.0, 0.0, 3.0), 1000.0), bulb("b", (0.0, 0.0, 3.0), 2000.0))
    res = plan(Scene(pair, t), br)
    np.testing.assert_allclose(res.outputs, [0.0, 0.45], atol=1e-4)


def test_output_budget_binds():
    res = two_by_two(LuxWish("T1", 200.0), LuxWish("T2", 200.0), budget=Budget(max_output=1.0))
    assert float(np.sum(res.outputs)) == pytest.approx(1.0, abs=1e-4)
    # symmetric: each lamp half; E = 0.5·(222.2 + 48) = 135.1 lx on both
    assert by_target(res, "T1") == pytest.approx(0.5 * (A_DOWN + A_CROSS), rel=0.005)
    assert not res.success and "output budget 1" in res.binding


def test_least_change_keeps_the_current_balance():
    # one target, two identical lamps: without least change an even split; with it, the
    # solution nearest the current outputs (0.8, 0.1) along o_a + o_b = 0.9
    lamps = (bulb("a", (0.0, 0.0, 3.0), 1000.0, level=0.8),
             bulb("b", (0.0, 0.0, 3.0), 1000.0, level=0.1))
    br = Brief(wishes=(LuxWish("T", 100.0, weight=1e6),), least_change=1.0,
               lamps=(LampFreedom("a"), LampFreedom("b")))
    res = plan(Scene(lamps, (Target("T", (0.0, 0.0, 0.0)),)), br)
    np.testing.assert_allclose(res.outputs, [0.8, 0.1], atol=1e-3)


def test_dimmer_steps_are_snapped_and_repredicted():
    lamps = (bulb("key", (0.0, 0.0, 3.0)),)
    res = plan(Scene(lamps, (Target("T1", (0.0, 0.0, 0.0)),)),
               Brief(wishes=(LuxWish("T1", 150.0),),
                     lamps=(LampFreedom("key", level_step=0.1),)))
    assert res.settings["key"].level == pytest.approx(0.7)  # 150/222.2 = 0.675 → 0.7
    assert res.prediction.lux[0] == pytest.approx(0.7 * A_DOWN, rel=1e-9)


def test_snapping_keeps_a_hard_limit():
    # exact: level 150/189.74 = 0.7906; the nearest 0.1 step (0.8) would give T2 151.8 lx,
    # over the hard 150 lx band, so the planner rounds down: 0.7 → T2 132.8, T1 155.6 lx
    lamps = (bulb("key", (0.0, 0.0, 3.0)),)
    targets = (Target("T1", (0.0, 0.0, 0.0)), Target("T2", (1.0, 0.0, 0.0)))
    res = plan(Scene(lamps, targets),
               Brief(wishes=(LuxWish("T1", 200.0), Band("T2", lux_max=150.0)),
                     lamps=(LampFreedom("key", level_step=0.1),)))
    e2 = point_lux(2000.0, (0, 0, 3), (1, 0, 0))
    exact = 150.0 / e2  # T2's band binds before T1's wish (200/222.2 = 0.9) is met
    assert exact == pytest.approx(0.7906, abs=1e-4)
    nearest, below = round(exact, 1), math.floor(exact * 10) / 10
    assert nearest * e2 > 150.0 >= below * e2  # so the expected level is the step below
    assert res.settings["key"].level == pytest.approx(below, abs=1e-12)  # what is commanded
    assert by_target(res, "T2") == pytest.approx(below * e2, rel=1e-9)
    assert by_target(res, "T2") <= 150.0
    assert by_target(res, "T1") == pytest.approx(below * A_DOWN, rel=1e-9)
