"""The culled, vectorised kernel against the slow obvious reference, on random rigs."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.direct import pack_lamps, unit_contributions
from twin.reference import reference_contributions
from twin.scene import Doors, Flaps, Lamp

coord = st.floats(-4.0, 4.0)
vec = st.tuples(coord, coord, coord).filter(lambda v: sum(x * x for x in v) > 1e-2)
angle = st.floats(-170.0, 170.0)


@st.composite
def rigs(draw) -> list[Lamp]:
    out = []
    for i in range(draw(st.integers(1, 6))):
        cone = draw(st.none() | st.floats(0.0, 180.0))
        doors = draw(st.none() | st.lists(angle, min_size=4, max_size=4))
        flaps = draw(st.none() | st.lists(coord, min_size=6, max_size=6))
        # each axis's (min, max) pair in order
        doors = doors and [v for a in range(2) for v in sorted(doors[2 * a:2 * a + 2])]
        flaps = flaps and [v for a in range(3) for v in sorted(flaps[2 * a:2 * a + 2])]
        out.append(Lamp(
            name=f"l{i}", position=draw(st.tuples(coord, coord, coord)), aim=draw(vec),
            up=draw(vec), intensity_cd=draw(st.floats(0.0, 1e4)),
            concentration=draw(st.sampled_from([0.0, 0.5, 1.0, 7.0, 300.0])),
            cone=None if cone is None else math.radians(cone),
            cone_soft=0.0 if cone is None else math.radians(draw(st.floats(0.0, 1.0)) * cone),
            doors=None if doors is None else Doors(*np.radians(doors),
                                                  soft=math.radians(draw(st.floats(0, 20)))),
            flaps=None if flaps is None else Flaps(*flaps, soft_m=draw(st.floats(0.0, 1.0))),
            attenuation=draw(st.none() | st.tuples(st.floats(0.1, 2), st.floats(0, 1),
                                                   st.floats(0, 1))),
            radius_m=draw(st.sampled_from([0.0, 0.3]))))
    return out


@settings(max_examples=150, deadline=None)
@given(rigs(), st.integers(0, 2 ** 31), st.booleans())
def test_kernel_matches_reference(lamps, seed, with_normals):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-5, 5, size=(300, 3))
    nrm = rng.normal(size=(300, 3)) if with_normals else None
    if nrm is not None:
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    fast = unit_contributions(pts, nrm, pack_lamps(lamps))
    slow = reference_contributions(pts, nrm, lamps)
    assert np.all(np.isfinite(fast)) and np.all(fast >= 0)
    scale = max(float(slow.max()), 1e-300)
    np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-12 * scale)
