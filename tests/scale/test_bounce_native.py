"""The compiled bounce gather (twin/bounce_native.py over twin/_native/bounce.c) against the
numpy reference (twin/bounce.py): the same paths from the same streams, so the same numbers
to rounding, receiver by receiver, on a set with a gel, a one-sided face and a coloured wall."""

from __future__ import annotations

import numpy as np
import pytest

import twin.bounce_native as bounce_native
from tests.photometry.synth import cos_power, write_ies
from twin import geometry as g
from twin.bounce import indirect
from twin.direct import pack_lamps, unit_contributions
from twin.photometry import read_photometry
from twin.raycast import make_caster
from twin.scene import Flaps, Lamp
from twin.shadows import prepare, ray_offset, scene_size

pytestmark = pytest.mark.skipif(bounce_native.compiled() is None,
                                reason="twin._native.bounce is not built")


def _set(gel_screen: bool = True):
    """A room (coloured walls), a red one-sided plinth and a green gel screen (or not: an
    opaque set, whose next-event estimation runs fused in C)."""
    def at(mesh, xyz):
        return g.transformed(mesh, g.transform_matrix(translate=xyz))

    room = at(g.box((6.0, 5.0, 3.5), g.SurfaceMaterial((0.7, 0.6, 0.5))),
              (0.0, 0.0, 1.75))
    red = g.SurfaceMaterial((0.8, 0.2, 0.2), two_sided=False)
    plinth = at(g.box((1.0, 1.0, 0.5), red), (0.0, 0.8, 0.25))
    gel = at(g.box((2.0, 0.02, 2.0), g.SurfaceMaterial((0.05, 0.05, 0.05),
                                                       transmittance=(0.1, 0.8, 0.1))),
             (-1.0, -0.5, 1.2))
    return g.combine([room, plinth, gel] if gel_screen else [room, plinth])


#: a warm lamp with a soft cone and a blue one with flaps and a higher concentration: the
#: opaque set's fused Warn pass meets culled, cut and coloured pairs
_TWO = (Lamp(name="warm", position=(-2.0, -1.8, 2.6), aim=(0.58, 0.52, -0.4),
             intensity_cd=3000.0, color=(1.0, 0.8, 0.6), cone=50.0, cone_soft=10.0),
        Lamp(name="blue", position=(2.2, 1.5, 3.0), aim=(-0.5, -0.4, -0.6), intensity_cd=2000.0,
             concentration=6.0, color=(0.5, 0.6, 1.0),
             flaps=Flaps(x_min=-1.0, x_max=0.6, y_min=-0.8, y_max=1.0)))


def _table_lamp(tmp_path) -> Lamp:
    """A measured lamp (an IES file of four unlike C-planes): the fused pass's table path."""
    v = np.arange(0.0, 90.01, 5.0)
    h = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
    cd = np.stack([cos_power(2500.0 * s, 3, v) for s in (1.0, 0.6, 0.3, 0.8, 1.0)])
    t = read_photometry(write_ies(tmp_path / "four.ies", h, v, cd))
    return Lamp(name="table", position=(0.5, -2.0, 3.2), aim=(0.0, 0.3, -1.0),
                intensity_cd=t.peak_cd, concentration=0.0, photometry=t)


def _floor(mesh, pack, n: int, seed: int):
    """n receivers facing up on the floor of the room (random, of seed), the ray offset and
    the casters: (pts, nrm, eps, caster, occ)."""
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-2.5, 2.5, n), rng.uniform(-2.2, 0.2, n),
                           np.full(n, 0.01)])
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    eps = ray_offset(scene_size(mesh.vertices, pts, pack.pos))
    return pts, nrm, eps, make_caster(mesh, "embree"), prepare(mesh, "embree")


@pytest.mark.parametrize("bounces,lamps", [(3, "gel"), (None, "gel"), (3, "two"),
                                           (None, "two"), (None, "table")],
                         ids=["k=3", "auto", "k=3-opaque", "auto-opaque", "auto-table"])
def test_compiled_gather_matches_the_numpy_reference(bounces, lamps, monkeypatch, tmp_path):
    gel = lamps == "gel"
    mesh = _set(gel)
    lamps = {"gel": (Lamp(name="a", position=(-2.0, -1.8, 2.6), aim=(0.58, 0.52, -0.4),
                          intensity_cd=3000.0),),
             "two": _TWO}.get(lamps) or (*_TWO, _table_lamp(tmp_path))
    pack = pack_lamps(lamps)
    pts, nrm, eps, caster, occ = _floor(mesh, pack, 40, 1)
    args = (pts, nrm, pack, mesh, caster, occ, eps, 64, bounces, 0.01, 4)
    assert bounce_native.nee_fused(pack, occ) is not gel  # the path under test
    assert (unit_contributions(pts, nrm, pack) > 0).any(axis=0).all()  # every lamp lights
    c = indirect(*args, direct=np.full(40, 300.0), lookahead=bounces is not None)
    monkeypatch.setattr(bounce_native, "_C", None)
    ref = indirect(*args, direct=np.full(40, 300.0), lookahead=bounces is not None)
    assert ref.lux.min() > 1.0 and ref.lux_err.min() > 0  # light was gathered, and sampled
    close = np.isclose(c.lux, ref.lux, rtol=1e-9, atol=0)
    assert close.mean() >= 0.95, np.max(np.abs(c.lux / ref.lux - 1))
    np.testing.assert_allclose(c.lux, ref.lux, rtol=0.05)  # a rare path may round apart
    np.testing.assert_allclose(c.rgb_tail, ref.rgb_tail, rtol=1e-6, atol=1e-9)
    assert c.bounces == ref.bounces and c.roulette == ref.roulette


@pytest.mark.parametrize("counts,lanes,groups", [
    ([3, 3, 3, 3], 1, [(0, 1), (1, 2), (2, 3), (3, 4)]),  # 12 paths / 4 per lane: 3 each
    ([10_000] * 3, 2, [(0, 1), (1, 2), (2, 3)]),  # a receiver is never split
    ([0, 0, 5, 0], 1, [(0, 3), (3, 4)]),  # receivers without paths still in one group
    ([1] * 20_000, 1, [(0, 5000), (5000, 10_000), (10_000, 15_000), (15_000, 20_000)]),
    ([1] * 40_000, 1, [(0, 8192), (8192, 16_384), (16_384, 24_576), (24_576, 32_768),
                       (32_768, 40_000)]),  # at most GROUP_PATHS paths a group
])
def test_receiver_groups_hold_whole_receivers(counts, lanes, groups):
    assert bounce_native.receiver_groups(np.array(counts), lanes) == groups


@pytest.mark.parametrize("bounces", [None, 2], ids=["auto", "k=2-lookahead"])
def test_groups_on_their_own_threads_give_the_numbers_of_shared_bounces(bounces, monkeypatch):
    """Receivers' groups walked to the end each on one thread, or one after another with
    each bounce's blocks shared over the threads: the same bits (each receiver's decisions
    are its own)."""
    mesh = _set(False)
    pack = pack_lamps(_TWO)
    n = 60
    pts, nrm, eps, caster, occ = _floor(mesh, pack, n, 2)
    counts = 40 + np.arange(n) % 9
    args = (pts, nrm, pack, mesh, caster, occ, eps, counts, bounces, 0.01, 7,
            np.full(n, 50.0), bounces is not None)
    assert len(bounce_native.receiver_groups(counts, 2)) >= 8  # shared out on 2 threads
    grouped = indirect(*args)
    monkeypatch.setattr(bounce_native, "GROUPS_PER_LANE", 10**9)  # never shared out
    shared = indirect(*args)
    assert grouped.lux.min() > 0 and grouped.lux_err.min() > 0  # light was gathered, sampled
    assert grouped.bounces >= 2 and (grouped.roulette if bounces is None else True)
    for k in ("rgb", "rgb_err", "lux", "lux_err", "rgb_tail"):
        assert np.array_equal(getattr(grouped, k), getattr(shared, k)), k
    assert (grouped.bounces, grouped.roulette) == (shared.bounces, shared.roulette)


@pytest.mark.parametrize("bounces", [None, 3], ids=["auto", "k=3-lookahead"])
def test_rays_traced_from_c_give_the_numbers_of_embreex(bounces, monkeypatch):
    """The C passes tracing in Embree themselves (twin/_native/embree_direct.h) and the
    passes around embreex's ``run``: the same float32 rays, the same answers, the same bits."""
    mesh = _set(False)
    pack = pack_lamps(_TWO)
    n = 50
    pts, nrm, eps, caster, occ = _floor(mesh, pack, n, 3)
    assert bounce_native.direct_scene(caster) is not None  # Embree bound from C
    assert bounce_native.direct_scene(occ.opaque) is not None
    args = (pts, nrm, pack, mesh, caster, occ, eps, 48, bounces, 0.01, 9, np.full(n, 80.0),
            bounces is not None)
    direct = indirect(*args)
    monkeypatch.setattr(bounce_native, "DIRECT", False)
    assert bounce_native.direct_scene(caster) is None
    via = indirect(*args)
    assert direct.lux.min() > 0 and direct.lux_err.min() > 0 and direct.bounces >= 3
    for k in ("rgb", "rgb_err", "lux", "lux_err", "rgb_tail"):
        assert np.array_equal(getattr(direct, k), getattr(via, k)), k
    assert (direct.bounces, direct.roulette) == (via.bounces, via.roulette)


def test_embree_from_c_answers_as_embreex_ray_by_ray():
    """trace() (Embree from C) against cast_rays' float32 rays through embreex's INTERSECT
    and meet, on random rays from inside the closed room: the same vertices, bit for bit."""
    C = bounce_native.compiled()
    mesh = _set(False)
    caster = make_caster(mesh, "embree")
    scene = bounce_native.direct_scene(caster)
    assert scene is not None
    rng = np.random.default_rng(4)
    m = 3000
    o = np.column_stack([rng.uniform(-2.9, 2.9, m), rng.uniform(-2.4, 2.4, m),
                         rng.uniform(0.1, 3.4, m)])
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    alive = np.arange(m, dtype=np.int64)
    faces = bounce_native.Faces(mesh)
    center = np.ascontiguousarray(caster.center, np.float64)
    out = [np.zeros(m, np.int64), np.zeros((m, 3)), np.zeros((m, 3)), np.zeros(m, np.int32)]
    n = C.trace(scene, o, d, alive, center, faces.normals, faces.two, *out)
    o32 = np.ascontiguousarray(o - center, np.float32)
    d32 = np.ascontiguousarray(d, np.float32)
    prim, tfar = bounce_native.intersect(caster, o32, d32)
    ref = [np.zeros(m, np.int64), np.zeros((m, 3)), np.zeros((m, 3)), np.zeros(m, np.int32)]
    n_ref = C.meet(o, d, alive, prim, tfar, faces.normals, faces.two, *ref)
    assert n == n_ref > 0.9 * m
    for a, b in zip(out, ref, strict=True):
        assert np.array_equal(a[:n], b[:n])
    assert (prim >= 0).sum() == n
    C.embree_raw(scene, o32, d32, np.zeros(0, np.float32), False)  # the benchmark's baseline
    C.embree_raw(scene, o32, d32, np.full(m, 0.5, np.float32), True)


def test_packets_of_16_rays_give_the_answers_of_single_rays():
    """trace/nee_trace in Embree's 16-ray packets against one ray at a time: the same bits."""
    C = bounce_native.compiled()
    mesh = _set(False)
    pack = pack_lamps(_TWO)
    n = 37  # groups whose last packets are partial
    pts, nrm, eps, caster, occ = _floor(mesh, pack, n, 5)
    args = (pts, nrm, pack, mesh, caster, occ, eps, 29 + np.arange(n) % 5, None, 0.01, 2,
            np.full(n, 80.0))
    was = C.embree_packets(True)
    try:
        packed = indirect(*args)
        C.embree_packets(False)
        single = indirect(*args)
    finally:
        C.embree_packets(was)
    assert packed.lux.min() > 0 and packed.bounces > 3
    for k in ("rgb", "rgb_err", "lux", "lux_err", "rgb_tail"):
        assert np.array_equal(getattr(packed, k), getattr(single, k)), k
