"""The geometric search: a barn door must close on the monitor but not on the face. Every
test runs on both paths of the shaping factors: the compiled one (twin/_native/plan.c) and
the numpy one (the reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import twin.plan.shape as shape
from tests.native_paths import both_paths
from tests.plan.plan_analytic import point_lux
from twin.plan import Band, Brief, LampFreedom, LuxWish, plan
from twin.plan.search import Problem
from twin.scene import Doors, Lamp, Scene, Target

# lamp 3 m in front of the face, aimed at it; lamp frame: z = +y, y = +z, x = −x (world)
KEY = Lamp(name="key", position=(0.0, -3.0, 1.5), aim=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0),
           intensity_cd=5000.0, concentration=2.0, doors=Doors(), level=0.2)
FACE = Target("face", (0.0, 0.0, 1.5), normal=(0.0, -1.0, 0.0))
MONITOR = Target("monitor", (1.5, 0.0, 1.5), normal=(0.0, -1.0, 0.0))  # at −26.57° in x
DOOR_RANGES = ((math.radians(-60), 0.0), None, None, None)

#: "c" or "numpy": which path computes the shaped columns for this module's tests
shape_path = both_paths(shape, "shape_path", "twin._native.plan")


def brief(**kw):
    return Brief(wishes=(LuxWish("face", 300.0), Band("monitor", lux_max=5.0)),
                 lamps=(LampFreedom("key", doors=DOOR_RANGES, **kw),))


def test_door_cuts_the_spill_and_keeps_the_face():
    per_unit = point_lux(5000.0, KEY.position, FACE.position, FACE.normal, c=2.0,
                         aim=KEY.aim)
    assert per_unit == pytest.approx(5000 / 9)
    open_monitor = point_lux(5000.0, KEY.position, MONITOR.position, MONITOR.normal, c=2.0,
                             aim=KEY.aim)
    assert 300 / per_unit * open_monitor > 100  # without the door the monitor gets > 100 lx
    res = plan(Scene((KEY,), (FACE, MONITOR)), brief(door_step=math.radians(1.0)))
    assert res.success, res.message
    lux = dict(zip(res.prediction.target_names, res.prediction.lux, strict=True))
    assert lux["face"] == pytest.approx(300.0, rel=0.005)
    assert lux["monitor"] <= 5.0
    x_min = math.degrees(res.settings["key"].doors.x_min)
    assert -26.57 < x_min < 0.0  # between the monitor's and the face's angle
    assert x_min == pytest.approx(round(x_min), abs=1e-9)  # snapped to 1° motor steps
    assert res.settings["key"].level == pytest.approx(300 / per_unit, abs=1e-4)


def test_outer_gradient_is_the_envelope_derivative():
    pb = Problem(Scene((KEY,), (FACE, MONITOR)), brief())
    pb.soften = math.radians(20.0)
    th = np.array([math.radians(-35.0)])
    f, g = pb.objective(th)
    h = 1e-5
    fp, _ = pb.objective(th + h)
    fm, _ = pb.objective(th - h)
    assert f > 0
    assert g[0] == pytest.approx((fp - fm) / (2 * h), rel=1e-3)


def test_shaping_factors_match_the_core_kernel():
    """The search's factorised columns and their derivatives against twin.direct."""
    from twin.plan.matrix import contribution_matrix
    from twin.scene import Flaps

    rng = np.random.default_rng(3)
    lamp = Lamp(name="spot", position=(0.3, -2.0, 3.0), aim=(0.0, 1.0, -1.2), intensity_cd=8000.0,
                concentration=4.0, cone=math.radians(30), cone_soft=math.radians(1.0),
                doors=Doors(soft=math.radians(0.5)), flaps=Flaps(y_max=1.0, soft_m=0.2))
    pts = rng.uniform([-2, -1, 0], [2, 3, 2], size=(300, 3))
    targets = tuple(Target(f"p{i}", tuple(p), normal=(0.0, -0.3, 1.0)) for i, p in enumerate(pts))
    ranges = tuple((math.radians(a), math.radians(b)) for a, b in
                   ((-40, 0), (0, 40), (-40, 0), (0, 40)))
    br = Brief(wishes=tuple(LuxWish(t.name, 100.0) for t in targets),
               lamps=(LampFreedom("spot", cone=(0.1, 0.8), doors=ranges,
                                  flaps=(None, None, None, (0.0, 2.0), None, None)),))
    pb = Problem(Scene((lamp,), targets), br)
    soft = math.radians(6.0)
    th = np.array([math.radians(25.0), math.radians(-20), math.radians(15), math.radians(-10),
                   math.radians(30), 0.8])
    A, dA = pb.matrix(th, soft, grad=True)
    core = contribution_matrix(pb.lamps_at(th, soft), pb.probes)
    np.testing.assert_allclose(A, core, rtol=1e-10, atol=1e-12)
    assert np.count_nonzero(dA) > 0
    for k in range(len(th)):
        h = np.zeros_like(th)
        h[k] = 1e-6
        fd = (contribution_matrix(pb.lamps_at(th + h, soft), pb.probes)
              - contribution_matrix(pb.lamps_at(th - h, soft), pb.probes))[:, 0] / 2e-6
        np.testing.assert_allclose(dA[:, k], fd, rtol=1e-4, atol=1e-4 * np.abs(fd).max())


def test_geometry_plan_is_reproducible():
    scene = Scene((KEY,), (FACE, MONITOR))
    a, b = plan(scene, brief()), plan(scene, brief())
    assert a.settings == b.settings
    np.testing.assert_array_equal(a.prediction.lux, b.prediction.lux)


def test_warm_re_plan_from_a_plan_keeps_it_and_costs_less():
    """Re-planning from the rig as the plan left it: the door stays between the monitor's and
    the face's angle, the face keeps its 300 lx, in fewer light evaluations."""
    scene = Scene((KEY,), (FACE, MONITOR))
    cold = plan(scene, brief())
    assert cold.success, cold.message
    warm = plan(scene.with_settings(cold.settings), brief(), warm=True)
    assert warm.success, warm.message
    assert warm.nfev < cold.nfev
    assert -26.57 < math.degrees(warm.settings["key"].doors.x_min) < 0.0
    lux = dict(zip(warm.prediction.target_names, warm.prediction.lux, strict=True))
    assert lux["face"] == pytest.approx(300.0, rel=0.005)
    assert lux["monitor"] <= 5.0
    assert warm.fun <= cold.fun + 1e-9
