"""The Warn kernel (compiled and numpy, see conftest.py) against hand-derived numbers and the
slow reference (twin/reference.py) on random rigs reaching every feature's edge cases."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import twin.direct as kernel
from twin.direct import PACKED_COLUMNS, illuminance, pack_lamps, unit_contributions
from twin.reference import reference_contributions
from twin.scene import Doors, Flaps, Lamp

I0 = 1000.0
DEG = math.pi / 180.0


def down(**kw) -> Lamp:
    """A lamp at the origin aimed down (−z); its frame: y = world +y, x = world −x."""
    base = dict(name="L", position=(0.0, 0.0, 0.0), aim=(0.0, 0.0, -1.0), intensity_cd=I0,
                concentration=0.0)
    base.update(kw)
    return Lamp(**base)


def e(lamps, points, normals=None) -> np.ndarray:
    pts = np.asarray(points, float).reshape(-1, 3)
    nrm = None if normals is None else np.asarray(normals, float).reshape(-1, 3)
    return unit_contributions(pts, nrm, pack_lamps(list(lamps)))


def floor_at(h: float, radii) -> tuple[np.ndarray, np.ndarray]:
    """Points on the plane z = −h at distances ``radii`` along world +y, normals up."""
    pts = np.array([(0.0, r, -h) for r in radii])
    return pts, np.tile([0.0, 0.0, 1.0], (len(pts), 1))


def test_the_fixture_switches_the_kernel(kernel_path):
    assert (kernel._C is None) == (kernel_path == "numpy")


# ---------------------------------------------------------------- hand-derived numbers

@pytest.mark.parametrize("c", [0.0, 1.0, 7.0, 300.0])
def test_warn_lamp_on_a_floor(c):
    # E(r) = I0 h^(c+1) / (h² + r²)^((c+3)/2)
    h, radii = 2.0, [0.0, 0.3, 1.0, 2.5]
    got = e([down(concentration=c)], *floor_at(h, radii))[:, 0]
    want = [I0 * h ** (c + 1) / (h * h + r * r) ** ((c + 3) / 2) for r in radii]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0)


def test_bare_bulb_lights_behind_a_concentrated_lamp_does_not():
    # a target 1 m behind the lamp, facing it: c = 0 gives I0/1², any c > 0 gives 0
    pts, nrm = [(0.0, 0.0, 1.0)], [(0.0, 0.0, -1.0)]
    assert e([down(concentration=0.0)], pts, nrm)[0, 0] == pytest.approx(I0, rel=1e-15)
    for c in (1e-12, 0.5, 1e6, math.inf):
        assert e([down(concentration=c)], pts, nrm)[0, 0] == 0.0
    # beside the lamp (γ = 90° exactly): c > 0 gives 0, c = 0 gives I0
    side = [(1.0, 0.0, 0.0)], [(-1.0, 0.0, 0.0)]
    assert e([down(concentration=2.0)], *side)[0, 0] == 0.0
    assert e([down(concentration=0.0)], *side)[0, 0] == pytest.approx(I0)


def test_huge_concentration_keeps_its_tail():
    # c = 10^6: 0.1° off the axis cos^c = exp(10^6 ln cos 0.1°) = exp(−1.523) ≈ 0.218
    c, g = 1e6, 0.1 * DEG
    p = [(0.0, math.sin(g), -math.cos(g))]
    n = [(0.0, -math.sin(g), math.cos(g))]  # facing the lamp: cos_i = 1
    got = e([down(concentration=c)], p, n)[0, 0]
    assert got == pytest.approx(I0 * math.exp(c * math.log(math.cos(g))), rel=1e-9)
    assert 0.2 < got / I0 < 0.24
    assert e([down(concentration=c)], [(0.0, 0.0, -3.0)])[0, 0] == pytest.approx(I0 / 9.0)


def test_infinite_concentration_is_a_needle(kernel_path):
    lamp = down(concentration=math.inf)
    got = e([lamp], [(0.0, 0.0, -2.0), (0.0, 1e-6, -2.0)])[:, 0]
    assert got[0] == pytest.approx(I0 / 4.0, rel=1e-15)
    assert got[1] == 0.0


def test_hard_and_soft_cone_edges():
    h, delta, w = 1.0, 20.0 * DEG, 4.0 * DEG
    ang = np.array([0.0, delta - w - 1e-4, delta - w / 2, delta - w / 4, delta - 1e-6,
                    delta + 1e-6])
    pts, nrm = floor_at(h, h * np.tan(ang))
    bare = I0 * h / (h * h + (h * np.tan(ang)) ** 2) ** 1.5
    hard = e([down(cone=delta)], pts, nrm)[:, 0]
    np.testing.assert_allclose(hard, np.where(ang < delta, bare, 0.0), rtol=1e-12)
    soft = e([down(cone=delta, cone_soft=w)], pts, nrm)[:, 0]
    t = (delta - ang) / w  # smoothstep 3t² − 2t³, 1 beyond t = 1, 0 outside the cone
    s = np.where(ang < delta, np.where(t >= 1, 1.0, t * t * (3 - 2 * t)), 0.0)
    np.testing.assert_allclose(soft, bare * s, rtol=1e-9, atol=1e-12 * I0)
    assert soft[2] == pytest.approx(0.5 * bare[2], rel=1e-9)


def test_cone_of_zero_and_of_180_degrees():
    ring = np.array([(math.sin(a), 0.0, -math.cos(a)) for a in np.radians(np.arange(0, 360, 10))])
    full = e([down(cone=math.pi)], ring, -ring)[:, 0]
    np.testing.assert_allclose(full, I0, rtol=1e-12)  # a bare bulb with a full cone
    needle = e([down(cone=0.0)], ring, -ring)[:, 0]
    assert needle[0] == pytest.approx(I0) and np.all(needle[1:] == 0.0)


def test_flaps_hard_soft_infinite_and_zero_width():
    # lamp frame of `down`: x = world −x, y = world +y, z = depth below the lamp
    pts = np.array([(-0.4, 0.0, -1.0), (-0.6, 0.0, -1.0), (0.6, 0.0, -1.0), (0.0, -0.45, -1.0),
                    (0.0, 0.0, -1.0)])
    bare = I0 / (1.0 + (pts[:, :2] ** 2).sum(1)) ** 1.5
    hard = e([down(flaps=Flaps(x_max=0.5, y_min=-0.5))], pts, np.tile([0, 0, 1.0], (5, 1)))
    np.testing.assert_allclose(hard[:, 0], bare * [1, 0, 1, 1, 1], rtol=1e-12)
    # soft 0.2 m: lamp x 0.4 is half way into x_max's band (smoothstep(0.5) = 0.5); lamp
    # y −0.45 is 1/4 into y_min's band: smoothstep(0.25) = 0.15625
    soft = e([down(flaps=Flaps(x_max=0.5, y_min=-0.5, soft_m=0.2))], pts,
             np.tile([0, 0, 1.0], (5, 1)))
    np.testing.assert_allclose(soft[:, 0], bare * [0.5, 0, 1, 0.15625, 1], rtol=1e-9)
    inf = e([down(flaps=Flaps(soft_m=0.3))], pts, np.tile([0, 0, 1.0], (5, 1)))
    np.testing.assert_allclose(inf[:, 0], bare, rtol=1e-12)  # infinite limits never cut
    # a zero-width range: hard lights its plane (x = 0 exactly), soft lights nothing
    zero_hard = e([down(flaps=Flaps(x_min=0.0, x_max=0.0))], pts, np.tile([0, 0, 1.0], (5, 1)))
    np.testing.assert_allclose(zero_hard[:, 0], bare * [0, 0, 0, 1, 1], rtol=1e-12)
    zero_soft = e([down(flaps=Flaps(x_min=0.0, x_max=0.0, soft_m=0.1))], pts,
                  np.tile([0, 0, 1.0], (5, 1)))
    assert np.all(zero_soft == 0.0)


def test_flaps_on_depth():
    got = e([down(flaps=Flaps(z_min=1.0, z_max=2.0, soft_m=0.2))],
            [(0, 0, -0.5), (0, 0, -1.1), (0, 0, -1.5), (0, 0, -2.5)])[:, 0]
    # depth 1.1 is half way into z_min's band
    np.testing.assert_allclose(got, [0.0, 0.5 * I0 / 1.21, I0 / 2.25, 0.0], rtol=1e-9)


@pytest.mark.parametrize("wide", [False, True])
def test_doors_hard_and_soft(wide):
    # lamp aimed +x, up +z: lamp y = world +z, lamp x = world +y. Limits inside ±90° take
    # the tangent test, an open (±180°) side the arctangent one
    out = dict(x_min=-math.pi, y_max=math.pi) if wide else dict(x_min=-80 * DEG, y_max=80 * DEG)
    lamp = dict(name="L", position=(0.0, 0.0, 0.0), aim=(1.0, 0.0, 0.0), intensity_cd=I0,
                concentration=0.0)
    angles = [(29.0, 0.0), (31.0, 0.0), (-60.0, 0.0), (0.0, -9.0), (0.0, -11.0), (25.0, 0.0)]
    wall = np.array([(2.0, 2.0 * math.tan(a * DEG), 2.0 * math.tan(b * DEG)) for a, b in angles])
    nrm = np.tile([-1.0, 0.0, 0.0], (len(wall), 1))
    d = np.linalg.norm(wall, axis=1)
    bare = I0 * (2.0 / d) / d ** 2
    hard = e([Lamp(**lamp, doors=Doors(x_max=30 * DEG, y_min=-10 * DEG, **out))], wall,
             nrm)[:, 0]
    np.testing.assert_allclose(hard, bare * [1, 0, 1, 1, 0, 1], rtol=1e-12)
    # soft 10°: 29° is 1/10 into x_max's band, 25° half way; −9° is 1/10 into y_min's
    soft = e([Lamp(**lamp, doors=Doors(x_max=30 * DEG, y_min=-10 * DEG, soft=10 * DEG, **out))],
             wall, nrm)[:, 0]
    s = 0.1 * 0.1 * (3 - 0.2)
    np.testing.assert_allclose(soft, bare * [s, 0, 1, s, 0, 0.5], rtol=1e-9)


def test_doors_open_past_90_degrees_light_behind_a_bare_bulb():
    # x door opened to 120°: atan2(x, z) = 100° (behind the lamp) is lit, 130° is not;
    # the −x side stays limited at −20°
    lamp = down(doors=Doors(x_min=-20 * DEG, x_max=120 * DEG))
    angs = np.radians([100.0, 130.0, -10.0, -30.0, 0.0])
    # lamp x = world −x, lamp z = world −z: world point (−sin a, 0, −cos a) at unit distance
    pts = np.column_stack([-np.sin(angs), np.zeros(5), -np.cos(angs)])
    got = e([lamp], pts, -pts)[:, 0]
    np.testing.assert_allclose(got, I0 * np.array([1, 0, 1, 0, 1]), rtol=1e-12)
    soft = e([down(doors=Doors(x_min=-20 * DEG, x_max=120 * DEG, soft=40 * DEG))], pts,
             -pts)[:, 0]
    # 100° is half way into x_max's 40° band: smoothstep(0.5) = 0.5 (behind the lamp
    # atan2(y, z) = ±180°: the open y sides have no door, so no soft edge, to dim it);
    # −10° is 1/4 into x_min's band: smoothstep(0.25) = 0.15625; 0° half way
    np.testing.assert_allclose(soft, I0 * np.array([0.5, 0, 0.15625, 0, 0.5]), rtol=1e-9)


def test_hearn_baker_attenuation_and_its_zero_denominator():
    pts = [(0.0, 0.0, -1.0), (0.0, 0.0, -2.0), (0.0, 0.0, -4.0)]
    got = e([down(attenuation=(0.5, 0.25, 0.125))], pts)[:, 0]
    # 1/(0.5 + 0.25 d + 0.125 d²) = 1/0.875 → clipped to 1; 1/1.5; 1/3.5
    np.testing.assert_allclose(got, I0 * np.array([1.0, 1 / 1.5, 1 / 3.5]), rtol=1e-14)
    zero = e([down(attenuation=(0.0, 0.0, 0.0))], pts)[:, 0]
    np.testing.assert_allclose(zero, I0, rtol=0)  # 1/0 = inf → min(1, inf) = 1


def test_disc_radius_and_a_target_at_the_lamp():
    # physical f = 1/(d² + r²): E = I0/(h² + r²) on the axis, finite at the lamp
    got = e([down(radius_m=0.3, concentration=1.0)], [(0, 0, -2.0), (0, 0, 0.0)],
            [(0, 0, 1.0), (0, 0, 1.0)])[:, 0]
    np.testing.assert_allclose(got, [I0 / 4.09, I0 / 0.09], rtol=1e-12)
    # a point lamp: floored at d² = 1e-24, the surface facing back along the aim
    point = e([down(concentration=3.0, cone=30 * DEG, doors=Doors(x_min=-0.5, x_max=0.5))],
              [(0.0, 0.0, 0.0)], [(0.0, 0.0, 1.0)])[0, 0]
    assert point == pytest.approx(I0 * 1e24, rel=1e-12)
    # the surface at the lamp facing along the aim is not lit (N·(lamp − p) = −N·aim < 0)
    assert e([down()], [(0.0, 0.0, 0.0)], [(0.0, 0.0, -1.0)])[0, 0] == 0.0


def test_normals_none_facing_and_grazing():
    p = [(0.0, 0.0, -2.0)] * 5
    g = 30 * DEG
    nrm = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0),
           (math.sin(g), 0.0, math.cos(g)), (0.0, math.cos(1e-9), -math.sin(1e-9))]
    got = e([down()], p, nrm)[:, 0]
    # facing, back-facing, grazing (N ⊥ L: not lit), 30° incidence, just behind grazing
    np.testing.assert_allclose(got, [I0 / 4, 0, 0, I0 / 4 * math.cos(g), 0], rtol=1e-12)
    # normals None: normal incidence, E⊥ = I0 f(d) whatever way a surface would face
    assert e([down()], p[:1])[0, 0] == pytest.approx(I0 / 4, rel=1e-15)
    # just in front of grazing: cos_i = sin 1e-9
    near = e([down()], [(0.0, 0.0, -2.0)], [(math.cos(1e-9), 0.0, math.sin(1e-9))])
    assert near[0, 0] == pytest.approx(I0 / 4 * math.sin(1e-9), rel=1e-9)


def test_many_targets_over_chunks_and_threads_and_weighted_sums():
    rng = np.random.default_rng(3)
    lamps = [down(name=f"l{i}", position=tuple(rng.uniform(-2, 2, 3) + [0, 0, 4]),
                  concentration=float(rng.uniform(0, 30)), cone=40 * DEG, cone_soft=5 * DEG,
                  doors=Doors(-0.3, 0.4, -0.2, 0.5, soft=0.05)) for i in range(24)]
    pts = np.column_stack([rng.uniform(-4, 4, (20_000, 2)), np.zeros(20_000)])
    nrm = np.tile([0.0, 0.0, 1.0], (20_000, 1))
    fast = unit_contributions(pts, nrm, pack_lamps(lamps))  # several chunks, two threads
    slow = reference_contributions(pts, nrm, lamps)
    assert (slow > 0).mean() > 0.05  # the test sees light, not only zeros
    np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-12 * slow.max())
    w = rng.uniform(0, 1, (24, 3))
    np.testing.assert_allclose(illuminance(pts, nrm, pack_lamps(lamps), w), slow @ w,
                               rtol=1e-9, atol=1e-12 * slow.max())


def test_bad_shapes_and_buffers_raise(kernel_path):
    pack = pack_lamps([down()])
    with pytest.raises((ValueError, IndexError)):
        unit_contributions(np.zeros((4, 2)), None, pack)
    if kernel_path == "numpy":
        return
    with pytest.raises(ValueError, match="normals"):
        unit_contributions(np.zeros((4, 3)), np.zeros((3, 3)), pack)
    with pytest.raises(ValueError, match="out"):
        kernel._C.unit(np.zeros((4, 3)), None, pack.packed, np.empty((3, 1)), 4, 1)
    with pytest.raises(ValueError, match="points"):
        kernel._C.unit(np.zeros((4, 3)), None, pack.packed, np.empty((5, 1)), 5, 1)
    out = np.empty((4, 1))
    with pytest.raises(ValueError, match="params"):
        kernel._C.unit(np.zeros((4, 3)), None, pack.packed[:, :10].copy(), out, 4, 1)
    bad = pack.packed.copy()
    names = [name for name, width in PACKED_COLUMNS for _ in range(width)]
    bad[0, names.index("flags")] = 0.5
    with pytest.raises(ValueError, match="flags"):
        kernel._C.unit(np.zeros((4, 3)), None, bad, out, 4, 1)
    with pytest.raises((TypeError, BufferError)):  # a read-only out is refused
        ro = np.empty((4, 1))
        ro.flags.writeable = False
        kernel._C.unit(np.zeros((4, 3)), None, pack.packed, ro, 4, 1)


def test_no_lamps_or_no_targets():
    assert unit_contributions(np.zeros((0, 3)), None, pack_lamps([down()])).shape == (0, 1)
    assert unit_contributions(np.zeros((3, 3)), None, pack_lamps([])).shape == (3, 0)


# ---------------------------------------------------------------- random rigs vs reference

coord = st.floats(-4.0, 4.0)
vec = st.tuples(coord, coord, coord).filter(lambda v: sum(x * x for x in v) > 1e-2)
door_angle = st.floats(-180.0, 180.0) | st.sampled_from([-180.0, -95.0, -90.0, 0.0, 89.0,
                                                          90.0, 120.0, 180.0])
# a flap axis's (min, max): finite, zero, or open on either side (never both limits at the
# same infinity, which lamp.flap_factor would treat differently for z than for x and y)
flap_pair = st.tuples(st.floats(-4.0, 4.0) | st.sampled_from([-math.inf, 0.0]),
                      st.floats(-4.0, 4.0) | st.sampled_from([math.inf, 0.0]))


@st.composite
def rigs(draw) -> list[Lamp]:
    out = []
    for i in range(draw(st.integers(1, 6))):
        cone = draw(st.none() | st.sampled_from([0.0, 180.0]) | st.floats(0.0, 180.0))
        doors = draw(st.none() | st.lists(door_angle, min_size=4, max_size=4))
        flaps = draw(st.none() | st.lists(flap_pair, min_size=3, max_size=3))
        doors = doors and [v for a in range(2) for v in sorted(doors[2 * a:2 * a + 2])]
        flaps = flaps and [v for pair in flaps for v in sorted(pair)]
        soft = st.sampled_from([0.0, 0.0, 0.5, 1.0]) | st.floats(0.0, 1.0)
        out.append(Lamp(
            name=f"l{i}", position=draw(st.tuples(coord, coord, coord)), aim=draw(vec),
            up=draw(vec), intensity_cd=draw(st.floats(0.0, 1e4)),
            concentration=draw(st.sampled_from([0.0, 1e-12, 0.5, 1.0, 7.0, 300.0, 1e6,
                                                math.inf])),
            cone=None if cone is None else math.radians(cone),
            cone_soft=0.0 if cone is None else math.radians(draw(soft) * cone),
            doors=None if doors is None else Doors(*np.radians(doors),
                                                  soft=math.radians(40 * draw(soft))),
            flaps=None if flaps is None else Flaps(*flaps, soft_m=draw(soft)),
            attenuation=draw(st.none() | st.just((0.0, 0.0, 0.0))
                             | st.tuples(st.floats(0, 2), st.floats(0, 1), st.floats(0, 1))),
            radius_m=draw(st.sampled_from([0.0, 0.3]))))
    return out


@settings(max_examples=200, deadline=None)
@given(rigs(), st.integers(0, 2 ** 31), st.sampled_from(["random", "grazing", "none"]))
def test_random_rigs_match_the_reference(kernel_path, lamps, seed, normals):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-5, 5, size=(200, 3))
    at = rng.integers(0, len(lamps), 8)
    pts[:8] = [lamps[k].position for k in at]  # targets at a lamp
    if normals == "none":
        nrm = None
    else:
        nrm = rng.normal(size=pts.shape)
        if normals == "grazing":  # normals (nearly) perpendicular to the first lamp
            d = pts - np.asarray(lamps[0].position)
            nrm -= (np.sum(nrm * d, 1) / np.maximum(np.sum(d * d, 1), 1e-300))[:, None] * d
            nrm += 1e-3 * rng.normal(size=pts.shape)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    fast = unit_contributions(pts, nrm, pack_lamps(lamps))
    # a target at a lamp looks exactly along its aim, onto that lamp's hard edges at 0
    # (cone 0, door or flap limits at 0) and c = inf's needle: tested by hand above
    lamp_pos = np.array([lp.position for lp in lamps])
    own = np.sum((pts[:, None] - lamp_pos[None]) ** 2, axis=2) < 1e-24
    # (numpy's warn_factor gives NaN for c = inf exactly on the axis, see the needle test)
    sane = fast if kernel_path == "c" else fast[~own]
    assert np.all(np.isfinite(sane)) and np.all(sane >= 0)
    with np.errstate(all="ignore"):
        slow = reference_contributions(pts, nrm, lamps)
    scale = max(float(np.nanmax(np.where(own, 0.0, slow))), 1e-300)
    np.testing.assert_allclose(fast[~own], slow[~own], rtol=1e-9, atol=1e-12 * scale)
