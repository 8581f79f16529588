"""Pan and tilt as the planner's geometric knobs, against hand-derived answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin import yoke as yk
from twin.plan import Brief, LampFreedom, LuxWish, plan
from twin.plan.aim import aimed_column, iso_view
from twin.plan.matrix import contribution_matrix
from twin.plan.rows import make_probes
from twin.scene import Lamp, Scene, Target

R = math.radians
YOKE = yk.make_yoke((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, R(450)), (0.0, R(300)))
POS = (1.5, -1.5, 4.0)


def _lamp(**kw) -> Lamp:
    base = dict(name="wash", position=POS, aim=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0),
                intensity_cd=9000.0, concentration=10.0, level=0.5)
    return Lamp(**{**base, **kw})


def test_aimed_column_matches_the_core_kernel_and_its_derivatives():
    rng = np.random.default_rng(5)
    pts = rng.uniform([-2, -2, 0], [2, 2, 2], size=(200, 3))
    targets = tuple(Target(f"p{i}", tuple(p), normal=(0.1, -0.2, 1.0))
                    for i, p in enumerate(pts))
    scene = Scene((_lamp(),), targets)
    probes = make_probes(scene, Brief(wishes=tuple(LuxWish(t.name, 1.0) for t in targets)))
    base, u = iso_view(scene.lamps[0], probes)
    pan, tilt, cone, soft = R(95.0), R(183.0), R(25.0), R(3.0)  # near the middle of the points
    col, d = aimed_column(scene.lamps[0], base, u, YOKE, pan, tilt, cone, soft, grad=True)
    lamp = _lamp(aim=tuple(yk.aim(YOKE, pan, tilt)), cone=cone, cone_soft=soft)
    ref = contribution_matrix([lamp], probes)[:, 0]
    assert np.count_nonzero(ref) > 20 and np.count_nonzero(ref == 0) > 20  # cut by the cone
    assert np.allclose(col, ref, rtol=1e-10, atol=1e-12 * ref.max())
    h = 1e-6
    for key, args in (("pan", (pan, tilt, cone)), ("tilt", (pan, tilt, cone)),
                      ("cone", (pan, tilt, cone))):
        i = ("pan", "tilt", "cone").index(key)
        up, dn = list(args), list(args)
        up[i] += h
        dn[i] -= h
        fd = (aimed_column(scene.lamps[0], base, u, YOKE, *up, soft)[0]
              - aimed_column(scene.lamps[0], base, u, YOKE, *dn, soft)[0]) / (2 * h)
        assert np.allclose(d[key], fd, rtol=1e-5, atol=1e-7 * ref.max()), key


def test_one_moving_light_aims_exactly_at_one_target():
    """The brief asks the face for twice what the lamp gives at full level aimed dead on:
    the best the planner can do is full level with ψ = 0, i.e. aim = unit(face − lamp)."""
    face = (0.0, 0.0, 1.6)
    d = np.subtract(face, POS)
    dist = float(np.linalg.norm(d))
    normal = tuple(-d / dist)  # facing the lamp: cos θ = 1
    e_max = 9000.0 / dist ** 2  # I0 cos^c 0 · cos 0 / d² at level 1 (linear dimmer)
    scene = Scene((_lamp(),), (Target("face", face, normal=normal),))
    br = Brief(wishes=(LuxWish("face", 2 * e_max),),
               lamps=(LampFreedom("wash", level=(0.0, 1.0), aim=YOKE),), starts=4)
    res = plan(scene, br)
    aim = np.asarray(res.settings["wash"].aim)
    psi = math.acos(min(1.0, float(aim @ (d / dist))))
    assert psi < 1e-5, math.degrees(psi)
    assert res.settings["wash"].level == pytest.approx(1.0)
    assert res.prediction.lux[0] == pytest.approx(e_max, rel=1e-8)


def test_two_targets_one_lamp_with_zoom_get_the_smallest_covering_cone():
    """Two targets 20° either side of the lamp's axis (as seen from the lamp), a flat beam
    (c = 0): lit only inside the cone. Least motion from a 5° cone: the smallest cone that
    lights both is 20° (the hard edge); the search's softened edge (plan_soft) may keep it
    up to that much wider, never narrower."""
    h = 3.0
    x = h * math.tan(R(20.0))
    lamp = _lamp(position=(0.0, 0.0, h), aim=(0.0, 0.0, -1.0), concentration=0.0,
                 cone=R(5.0), level=1.0)
    targets = (Target("a", (-x, 0.0, 0.0)), Target("b", (x, 0.0, 0.0)))
    e = 9000.0 * h / math.hypot(h, x) ** 3  # flat beam: I0 cos θ / r², θ = 20°
    br = Brief(wishes=(LuxWish("a", e), LuxWish("b", e)), least_motion=1e-3,
               lamps=(LampFreedom("wash", level=None, cone=(R(5.0), R(40.0))),),
               plan_soft=R(0.5))
    res = plan(Scene((lamp,), targets), br)
    cone = math.degrees(res.settings["wash"].cone)
    assert 20.0 <= cone <= 20.0 + 0.5 + 1e-6, cone
    assert res.prediction.lux == pytest.approx([e, e], rel=1e-9)


def test_two_targets_one_moving_light_aim_free_bisects_with_the_smallest_cone():
    """Aim and zoom both free. Seen from the lamp the targets lie β ∓ α = 13° and 37° off
    its (straight down) start aim, in one plane, at 2 m and 3.5 m, each facing the lamp.
    Wishes I0 cos^c α / r² (c = 10): each target must be exactly α off the aim, and the one
    direction α from both is their bisector, β = 25° off vertical (pan 225°, tilt 175°).
    The smallest cone covering both is then α = 12° (hard); the search's edge (plan_soft
    w = 0.5°, smoothstep from ψ = δ − w to δ) needs δ = α + w to give them full light, so
    the planned cone is 12.5°. The centroid start of the search is 3.3° off the bisector:
    the planner moves it there."""
    beta, alpha, c, w = R(25.0), R(12.0), 10.0, R(0.5)
    pos = np.array((0.0, 0.0, 3.0))
    targets, wishes = [], []
    for name, g, r in (("a", beta - alpha, 2.0), ("b", beta + alpha, 3.5)):
        d = np.array((math.sin(g), 0.0, -math.cos(g)))
        targets.append(Target(name, tuple(pos + r * d), normal=tuple(-d)))
        wishes.append(LuxWish(name, 9000.0 * math.cos(alpha) ** c / r ** 2))
    lamp = _lamp(position=tuple(pos), cone=R(5.0), level=1.0, concentration=c)
    br = Brief(wishes=tuple(wishes), least_motion=1e-4, plan_soft=w,
               lamps=(LampFreedom("wash", level=None, cone=(R(5.0), R(40.0)), aim=YOKE),))
    res = plan(Scene((lamp,), tuple(targets)), br)
    aim = np.asarray(res.settings["wash"].aim)
    bisector = np.array((math.sin(beta), 0.0, -math.cos(beta)))
    assert math.degrees(math.acos(min(1.0, float(aim @ bisector)))) < 0.01
    pan, tilt = yk.angles(YOKE, tuple(aim))
    assert (math.degrees(pan), math.degrees(tilt)) == pytest.approx((225.0, 175.0), abs=0.01)
    assert math.degrees(res.settings["wash"].cone) == pytest.approx(12.5, abs=0.01)
    assert res.prediction.lux == pytest.approx([x.lux for x in wishes], rel=1e-3)
