"""Shadow-ray construction on the compiled builder (twin/_native/rays.c) and on the numpy
reference it replaces: hand-derived ray geometry, hand-derived shadows on both paths, and the
two paths bit for bit on random inputs from millimetre to kilometre scenes.

``ray_builder`` (autouse, module scope) runs every test of a module on both paths;
tests/geometry/test_raycast.py and test_shadows.py import it too.
"""

import numpy as np
import pytest

import twin.raycast.base as base
from tests.native_paths import both_paths
from twin import geometry as g
from twin.raycast.base import segment_rays
from twin.raycast.embree import THREADED_MIN, EmbreeCaster

COMPILED = base._C


#: "c" or "numpy": which ray builder segment_rays and the Embree adapter use
ray_builder = both_paths(base, "ray_builder", "twin._native.rays")


F32 = np.float32


def f32_close(a, b, scale):
    """Equal to float32 rounding of numbers of size ``scale``."""
    return np.allclose(np.asarray(a, float), b, rtol=0, atol=4e-7 * scale)


# -- ray geometry by hand --------------------------------------------------------------------
def test_normal_offset_on_the_lamp_side():
    """p on a floor (n = +z), q 2 m above / below: the origin moves ε toward q's side, the
    direction is the unit segment from there, tfar = |q − p − ε s n| − ε = 2 − 2ε."""
    eps = 0.01
    p = np.zeros((2, 3))
    n = np.array([[0, 0, 1.0]] * 2)
    q = np.array([[0, 0, 2.0], [0, 0, -2.0]])
    o, d, t = segment_rays(p, n, q, eps, None, F32)
    assert o.dtype == d.dtype == F32 and t.dtype == np.float64
    assert o.tolist() == [[0, 0, F32(0.01)], [0, 0, F32(-0.01)]]
    assert d.tolist() == [[0, 0, 1.0], [0, 0, -1.0]]
    assert t == pytest.approx([1.98, 1.98], rel=1e-15)


def test_slanted_normal_offset():
    """n = (0, 0, 1), q − p = (3, 0, 4): origin p + ε n, direction (3, 0, 4 − ε)/|·|."""
    eps = 1e-3
    p = np.array([[1.0, 2.0, 0.0]])
    o, d, t = segment_rays(p, np.array([[0, 0, 1.0]]), p + [3.0, 0, 4.0], eps, None, F32)
    v = np.array([3.0, 0.0, 4.0 - eps])
    assert f32_close(o, [[1.0, 2.0, eps]], 2)
    assert f32_close(d, [v / np.linalg.norm(v)], 1)
    assert t[0] == pytest.approx(np.linalg.norm(v) - eps, rel=1e-14)


def test_offset_along_the_segment_without_normals():
    """(1, 2, 3) → (4, 6, 3): length 5, unit (0.6, 0.8, 0); origin ε along it, tfar 5 − 2ε,
    origins relative to the centre."""
    eps = 0.05
    c = np.array([1.0, 1.0, 1.0])
    o, d, t = segment_rays(np.array([[1.0, 2.0, 3.0]]), None, np.array([[4.0, 6.0, 3.0]]), eps,
                           c, F32)
    assert f32_close(o, [[0.03, 1.04, 2.0]], 3)
    assert f32_close(d, [[0.6, 0.8, 0.0]], 1)
    assert t[0] == pytest.approx(4.9, rel=1e-15)


def test_zero_length_and_short_segments_have_no_positive_tfar():
    """A point on the lamp (q = p) and a segment shorter than its offsets: tfar ≤ 0, finite
    rays (no NaN from 0/0)."""
    eps = 0.01
    p = np.array([[0.5, 0.5, 0.5]] * 3)
    q = p + np.array([[0, 0, 0], [0, 0, 0.015], [0, 0, 0.019]])
    for nrm in (None, np.array([[0, 0, 1.0]] * 3)):
        o, d, t = segment_rays(p, nrm, q, eps, None, F32)
        assert np.all(np.isfinite(o)) and np.all(np.isfinite(d)) and np.all(np.isfinite(t))
        assert np.all(t <= 0), t
    # without normals: t = |v| − 2ε exactly; q = p keeps a zero direction
    o, d, t = segment_rays(p, None, q, eps, None, F32)
    assert t == pytest.approx([-0.02, -0.005, -0.001], abs=1e-15)
    assert d[0].tolist() == [0, 0, 0]


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_scaled_set_gives_scaled_rays(scale):
    """The same segments in mm, m and km, ε scaled alike, re-centred on a far-away centre:
    the same unit directions; origins and tfar scale (to float32 of the set's size)."""
    rng = np.random.default_rng(3)
    c = np.array([1e6, -2e6, 5e5]) * scale
    p = rng.uniform(-1, 1, (200, 3))
    q = p + rng.normal(size=(200, 3))
    nrm = rng.normal(size=(200, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    eps = 1e-5
    o1, d1, t1 = segment_rays(p + c / scale, nrm, q + c / scale, eps, c / scale, F32)
    o, d, t = segment_rays(p * scale + c, nrm, q * scale + c, eps * scale, c, F32)
    assert f32_close(d, d1, 1)
    assert f32_close(o, o1 * scale, 4 * scale)
    assert t == pytest.approx(t1 * scale, rel=1e-8)


def test_one_end_broadcast_like_the_renderer():
    """The renderer passes one lamp point broadcast to every receiver: same rays as a full
    copy of it."""
    rng = np.random.default_rng(4)
    p = rng.normal(size=(50, 3))
    nrm = rng.normal(size=(50, 3))
    q = np.array([0.3, -0.2, 3.0])
    a = segment_rays(p, nrm, np.broadcast_to(q, p.shape), 1e-4, q, F32)
    b = segment_rays(p, nrm, np.tile(q, (50, 1)), 1e-4, q, F32)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)
    # the ray ends ε short of q: o + tfar d lands on q − ε d
    end = a[0].astype(float) + a[2][:, None] * a[1].astype(float)
    assert f32_close(end, -1e-4 * a[1].astype(float), 4)


# -- the two paths bit for bit ---------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_compiled_rays_are_the_numpy_rays_bit_for_bit(scale):
    """Random segments (with zero-length ones and points on the lamp) far from the world
    origin: the compiled builder performs numpy's float64 operations in numpy's order, so
    origins, directions and tfar are identical, not just close."""
    if COMPILED is None:
        pytest.skip("twin._native.rays is not built")
    rng = np.random.default_rng(5)
    n = 5000
    c = rng.normal(size=3) * 1e4 * scale
    p = c + rng.normal(size=(n, 3)) * scale
    q = p + rng.normal(size=(n, 3)) * scale * 10.0 ** rng.uniform(-6, 1, (n, 1))
    q[:20] = p[:20]  # points on the lamp
    nrm = rng.normal(size=(n, 3))
    nrm[20:40] = 0.0  # degenerate normals: offset 0, the sign test on 0
    nrm[40:] /= np.linalg.norm(nrm[40:], axis=1, keepdims=True)
    eps = 1e-5 * scale
    for normals in (None, nrm):
        for center in (None, c):
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(base, "_C", COMPILED)
                fast = segment_rays(p, normals, q, eps, center, F32)
                mp.setattr(base, "_C", None)
                ref = segment_rays(p, normals, q, eps, center, F32)
            for x, y in zip(fast, ref, strict=True):
                assert x.dtype == y.dtype and np.array_equal(x, y)


def test_float64_rays_stay_on_numpy():
    """dtype float64 (the model's own segments) is never narrowed by the compiled path."""
    p = np.array([[0.1, 0.2, 0.3]])
    o, d, t = segment_rays(p, None, p + [0, 0, 1.0 / 3.0], 1e-9, None, np.float64)
    # float32 would put the origin ~1e-8 off (0.3 is not a float32); float64 keeps the 1e-9
    assert o.dtype == d.dtype == np.float64
    assert abs(o[0, 2] - 0.3 - 1e-9) < 1e-15
    assert t[0] == pytest.approx(1.0 / 3.0 - 2e-9, rel=1e-15)


# -- occlusion, hand-derived -----------------------------------------------------------------
def flag_scene(scale=1.0):
    """An opaque 1 m × 1 m flag at z = 1.5 over the origin (× scale)."""
    return g.transformed(g.quad((1.0, 1.0)), g.transform_matrix((0, 0, 1.5 * scale),
                                                                scale=scale))


def flag_grid(n, rng, scale=1.0):
    """Floor targets (n, 3) and lamps (2, 3) at height 3 over x = 0 and x = 1, and each pair's
    hand-derived shadow: the segment target → lamp crosses z = 1.5 half way, at
    ((x + x_l)/2, y/2), so the flag (|·| < 0.5) blocks it iff |x + x_l| < 1 and |y| < 1.
    Targets stay ≥ 2 cm from those edges."""
    xy = rng.uniform(-2.5, 2.5, (3 * n, 2))
    lx = np.array([0.0, 1.0])
    away = np.ones(len(xy), bool)
    for x_l in lx:
        away &= np.abs(np.abs(xy[:, 0] + x_l) - 1) > 0.02
    away &= np.abs(np.abs(xy[:, 1]) - 1) > 0.02
    xy = xy[away][:n]
    pts = np.column_stack([xy, np.zeros(len(xy))]) * scale
    lamps = np.column_stack([lx, [0, 0], [3, 3]]) * scale
    shadow = [(np.abs(xy[:, 0] + x_l) < 1) & (np.abs(xy[:, 1]) < 1) for x_l in lx]
    return pts, lamps, np.stack(shadow, axis=1)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_pairs_hidden_by_a_flag(threads, scale):
    """occluded_pairs / pair_visibility over more pairs than THREADED_MIN, in shuffled order,
    lamps offset along their aim and targets along their normal by ε: every pair's answer is
    the hand-derived one, in mm and in km."""
    rng = np.random.default_rng(6)
    pts, lamps, shadow = flag_grid(THREADED_MIN + 500, rng, scale)  # > 1 chunk
    ti, li = np.nonzero(np.ones(shadow.shape, bool))
    perm = rng.permutation(len(ti))
    ti, li = ti[perm], li[perm]
    c = EmbreeCaster(flag_scene(scale), threads=threads)
    aim = np.tile([0, 0, -1.0], (2, 1))
    up = np.tile([0, 0, 1.0], (len(pts), 1))
    eps = 1e-5 * 5 * scale
    blocked = c.occluded_pairs(lamps, pts, li, ti, eps, aim, up)
    assert blocked.dtype == bool
    assert np.array_equal(blocked, shadow[ti, li])
    vis = c.pair_visibility(lamps, pts, li, ti, eps, aim, up)
    assert vis.dtype == np.float64
    assert np.array_equal(vis, np.where(shadow[ti, li], 0.0, 1.0))
    # already-offset ends, the call lamp_visibility made before
    assert np.array_equal(c.occluded_pairs(lamps + eps * aim, pts + eps * up, li, ti),
                          shadow[ti, li])


def test_pair_index_out_of_range_is_an_error():
    c = EmbreeCaster(flag_scene())
    lamps = np.array([[0, 0, 3.0]])
    pts = np.array([[0, 0, 0.0], [2, 0, 0.0]])
    with pytest.raises(IndexError):
        c.occluded_pairs(lamps, pts, np.array([0, 1]), np.array([0, 1]))
    with pytest.raises(IndexError):
        c.occluded_pairs(lamps, pts, np.array([0, 0]), np.array([0, 2]))
    with pytest.raises(ValueError):
        c.occluded_pairs(lamps, pts, np.array([0, 0]), np.array([0]))


@pytest.mark.parametrize("threads", [1, 2])
def test_segments_hidden_by_a_flag(threads):
    """occluded_segments (normal offsets, ε short of the lamp) over the same grid, with
    per-row lamp points and with one lamp point broadcast; a segment shorter than its
    offsets is never blocked."""
    rng = np.random.default_rng(7)
    pts, lamps, shadow = flag_grid(THREADED_MIN + 100, rng)
    c = EmbreeCaster(flag_scene(), threads=threads)
    up = np.tile([0, 0, 1.0], (len(pts), 1))
    eps = 1e-4
    for k in range(2):
        ends = np.broadcast_to(lamps[k], pts.shape)
        assert np.array_equal(c.occluded_segments(pts, up, ends, eps), shadow[:, k])
        assert np.array_equal(c.occluded_segments(pts, None, ends.copy(), eps), shadow[:, k])
    # q = p under the flag: no segment, nothing blocks it
    assert c.occluded_segments(pts[:3], up[:3], pts[:3], eps).tolist() == [False] * 3


def test_renderer_raw_query_on_built_rays():
    """The renderer's path: float32 rays from segment_rays(..., center, float32) straight into
    raw_occluded (0 blocked, −1 clear): under the flag blocked, beside it clear, a point on
    the lamp (tfar ≤ 0) left to the caller's tfar > 0 test."""
    c = EmbreeCaster(flag_scene())
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 3.0]])
    q = np.array([0.0, 0.0, 3.0])
    o, d, t = segment_rays(p, np.tile([0, 0, 1.0], (3, 1)), np.broadcast_to(q, p.shape), 1e-4,
                           c.center, F32)
    r = c.raw_occluded(o, d, np.minimum(t, 1e30).astype(F32))
    assert ((r == 0) & (t > 0)).tolist() == [True, False, False]
    assert r[:2].tolist() == [0, -1]
