"""The same exact ray tests on the numpy reference caster and the Embree caster."""

import numpy as np
import pytest

# every test here on the compiled shadow-ray builder and on the numpy reference
from tests.geometry.test_native_rays import ray_builder  # noqa: F401
from twin import geometry as g
from twin.raycast import make_caster
from twin.raycast.embree import EmbreeCaster
from twin.tolerances import F32_REL


def test_embreex_occluded_codes():
    """embreex's OCCLUDED query with dists: 0 blocked, −1 clear (GUIDE §4)."""
    c = EmbreeCaster(g.quad((2.0, 2.0)))
    o = np.array([[0.2, 0.1, 1.0], [0.2, 0.1, 1.0], [5.0, 5.0, 1.0]], np.float32)
    d = np.array([[0, 0, -1]] * 3, np.float32)
    t = np.array([2.0, 0.5, 2.0], np.float32)
    assert c.raw_occluded(o, d, t).tolist() == [0, -1, -1]


def test_first_hit_distance_barycentrics_normal(caster_kind):
    tri = g.from_arrays(np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0]], float), np.array([[0, 1, 2]]))
    c = make_caster(tri, caster_kind)
    o = np.array([[0.5, 0.25, 3.0], [0.5, 0.25, -1.5], [1.5, 1.5, 1.0]])
    d = np.array([[0, 0, -1.0], [0, 0, 1.0], [0, 0, -1.0]])
    h = c.intersect(o, d)
    assert h.face.tolist() == [0, 0, -1]
    assert np.allclose(h.t[:2], [3.0, 1.5], rtol=F32_REL)
    assert np.isinf(h.t[2])
    # p = (1-u-v) v0 + u v1 + v v2 → u = x/2, v = y/2
    assert np.allclose(h.bary[:2], [[0.25, 0.125]] * 2, atol=1e-6)
    assert np.allclose(h.normal[:2], [0, 0, 1])  # by winding, both sides
    assert np.allclose(h.points(o, d)[:2], [[0.5, 0.25, 0.0]] * 2, atol=1e-6)


def test_occluded_respects_tfar_and_both_sides(caster_kind):
    c = make_caster(g.box((2.0, 2.0, 2.0)), caster_kind)
    o = np.array([[0, 0, 5.0]] * 3 + [[0.0, 0.0, 0.0]])
    d = np.array([[0, 0, -1.0]] * 3 + [[1.0, 0, 0]])
    t = np.array([3.99, 4.01, 100.0, 0.99])
    # the top face is 4 away; from inside the box the wall at x = 1 is 1 away
    assert c.occluded(o, d, t).tolist() == [False, True, True, False]
    assert c.occluded(o[3:], d[3:], [1.01]).tolist() == [True]


def test_box_hit_distances(caster_kind):
    c = make_caster(g.box((1.0, 1.0, 1.0)), caster_kind)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = -10.0 * dirs  # from 10 m out, straight at the centre
    h = c.intersect(o, dirs)
    # distance to the centre minus the distance from the centre to the box along the ray
    exact = 10.0 - 0.5 / np.max(np.abs(dirs), axis=1)
    assert h.hit.all()
    assert np.allclose(h.t, exact, rtol=F32_REL, atol=1e-5)


def test_far_from_origin_keeps_precision(caster_kind):
    """A set 1000 km from the world origin: the adapter re-centres before float32."""
    off = np.array([1e6, -2e6, 5e5])
    m = g.transformed(g.quad((1.0, 1.0)), g.transform_matrix(tuple(off)))
    c = make_caster(m, caster_kind)
    o = off + np.array([[0.3, 0.0, 1e-3], [0.5 + 1e-3, 0.0, 1e-3]])
    d = np.array([[0, 0, -1.0]] * 2)
    assert c.occluded(o, d, [2e-3, 2e-3]).tolist() == [True, False]


def test_empty_mesh_never_hits(caster_kind):
    c = make_caster(g.empty(), caster_kind)
    assert c.occluded(np.zeros((2, 3)), np.ones((2, 3)), [1.0, 1.0]).tolist() == [False] * 2
    assert c.intersect(np.zeros((2, 3)), np.ones((2, 3))).face.tolist() == [-1, -1]


def test_threaded_split_matches_single_thread():
    m = g.sphere(1.0, 3)
    rng = np.random.default_rng(2)
    o = rng.uniform(-2, 2, (20000, 3))
    d = rng.normal(size=(20000, 3))
    one = EmbreeCaster(m, threads=1).intersect(o, d)
    two = EmbreeCaster(m, threads=2).intersect(o, d)
    assert np.array_equal(one.face, two.face)
    ref = make_caster(m, "numpy").occluded(o[:2000], d[:2000], np.full(2000, 1.5))
    emb = EmbreeCaster(m).occluded(o[:2000], d[:2000], np.full(2000, 1.5))
    # float32 may flip rays that graze an edge: allow a handful in 2000
    assert np.sum(ref != emb) <= 4


@pytest.mark.parametrize("kind", ["nope"])
def test_unknown_kind(kind):
    with pytest.raises(ValueError):
        make_caster(g.quad((1, 1)), kind)
