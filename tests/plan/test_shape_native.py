"""The compiled shaping factors (twin/_native/plan.c) against the numpy reference path of
twin.plan.shape.ShapeStack, on lamps with every kind of knob, soft and hard edges, infinite
limits and a cone whose edge is capped by its own angle; and bad calls refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

import twin.plan.shape as shape
from twin.plan import Brief, LampFreedom, LuxWish
from twin.plan.search import Problem
from twin.scene import Doors, Flaps, Lamp, Scene, Target

pytestmark = pytest.mark.skipif(shape._C is None, reason="twin._native.plan is not built")


def problem() -> Problem:
    rng = np.random.default_rng(11)
    lamps = (
        Lamp(name="a", position=(0.3, -2.0, 3.0), aim=(0.0, 1.0, -1.2), intensity_cd=8000.0,
             concentration=4.0, cone=math.radians(30), cone_soft=math.radians(1.0),
             doors=Doors(soft=math.radians(0.5)), flaps=Flaps(y_max=1.0, soft_m=0.2)),
        Lamp(name="b", position=(-1.0, -1.0, 2.5), aim=(0.3, 0.5, -1.0), intensity_cd=5000.0,
             concentration=2.0, flaps=Flaps(soft_m=0.0)),
        Lamp(name="c", position=(1.5, 0.0, 3.5), aim=(-0.2, 0.1, -1.0), intensity_cd=3000.0,
             cone=math.radians(5.0), doors=Doors()),
    )
    pts = rng.uniform([-2, -1, 0], [2, 3, 2], size=(400, 3))
    targets = tuple(Target(f"p{i}", tuple(p), normal=(0.0, -0.3, 1.0))
                    for i, p in enumerate(pts))
    deg = [(math.radians(a), math.radians(b)) for a, b in ((-40, 0), (0, 40), (-40, 0), (0, 40))]
    brief = Brief(wishes=tuple(LuxWish(t.name, 100.0) for t in targets), lamps=(
        LampFreedom("a", cone=(0.1, 0.8), doors=tuple(deg),
                    flaps=(None, None, None, (0.0, 2.0), None, None)),
        LampFreedom("b", flaps=((-2.0, 0.0), (0.0, 2.0), None, None, (0.5, 3.0), None)),
        LampFreedom("c", cone=(0.02, 0.6), doors=(deg[0], None, None, deg[3]))))
    return Problem(Scene(lamps, targets), brief)


@pytest.mark.parametrize("soften_deg", [0.0, 2.0, 6.0, 40.0])
def test_compiled_columns_and_derivatives_match_numpy(soften_deg):
    pb = problem()
    st = pb.stack
    rng = np.random.default_rng(int(soften_deg))
    lo = np.array([k.lo for k in pb.knobs])[pb.order]
    hi = np.array([k.hi for k in pb.knobs])[pb.order]
    lit = moving = 0
    for _ in range(5):
        th = rng.uniform(lo, hi)
        soft = math.radians(soften_deg)
        ref_col, ref_d = st(th, soft, True)
        col, d = st.columns(th, soft, True)
        lit += np.count_nonzero(ref_col)
        moving += np.count_nonzero(ref_d)
        np.testing.assert_allclose(col, ref_col, rtol=1e-12, atol=1e-12 * ref_col.max())
        np.testing.assert_allclose(d, ref_d, rtol=1e-10, atol=1e-10 * max(abs(ref_d).max(), 1))
        col_only, none = st.columns(th, soft, False)
        assert none is None
        np.testing.assert_array_equal(col_only, col)
    assert lit > 300  # there was light to compare, and edges that move it
    assert soften_deg == 0.0 or moving > 50


def test_bad_calls_are_refused():
    st = problem().stack
    n_p = st.base.shape[0]
    th = np.array([0.3] * len(st.knobs))
    prm = st.params(th, 0.1)
    col, out = np.empty((st.m, n_p)), np.empty((len(st.knobs), n_p))
    with pytest.raises(ValueError, match="views"):
        shape._C.shape(st.views[:1], prm, st.knob_lamp, st.knob_slot, col, out, st.m, n_p,
                       len(st.knobs))
    bad_slot = st.knob_slot.copy()
    bad_slot[0] = 11.0
    with pytest.raises(ValueError, match="slot"):
        shape._C.shape(st.views, prm, st.knob_lamp, bad_slot, col, out, st.m, n_p,
                       len(st.knobs))
    with pytest.raises(ValueError, match="lamp by lamp"):
        shape._C.shape(st.views, prm, st.knob_lamp[::-1].copy(), st.knob_slot, col, out, st.m,
                       n_p, len(st.knobs))
