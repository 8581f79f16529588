"""A map's numbers do not depend on how its points are split: chunk sizes, thread counts, a
point computed alone (issue 17). Every point's random numbers come from the global seed and
its index (twin.streams), at every sampled stage: soft discs, the bounce pilot, the first
gather and the extra paths the tolerance asks for."""

from __future__ import annotations

import numpy as np
import pytest

import twin.bounce_native as bounce_native
from rig import api
from rig.config import load_config
from tests.native_paths import both_paths
from twin import executor
from twin.maps import MapJob, grid_illuminance, predict_chunk, rectangle_grid
from twin.streams import GOLDEN, mix, uniform

bounce_path = both_paths(bounce_native, "bounce_path", "twin._native.bounce")


@pytest.fixture(scope="module")
def room():
    cfg = load_config("configs/cyc-room.toml")
    grid = rectangle_grid("floor", [-2.9, -2.4, 0.0], [5.8, 0, 0], [0, 4.8, 0], 1.0,
                          offset=0.01)
    return api.scene_at(cfg, None), grid, cfg.geometry


def _map(room, chunk, **kw):
    scene, grid, geo = room
    opts = dict(samples=8, bounces=None, seed=5, tolerance=0.1)
    opts.update(kw)
    return grid_illuminance(scene, grid, geo, "bounce", chunk=chunk, **opts)


def _same(a, b):
    return (np.array_equal(a.lux, b.lux, equal_nan=True)
            and np.array_equal(a.lux_err, b.lux_err, equal_nan=True)
            and np.array_equal(a.rgb, b.rgb, equal_nan=True))


@pytest.mark.parametrize("kw", [{}, {"tolerance": None, "bounces": 2}], ids=["tolerance", "k=2"])
def test_any_chunking_and_thread_count_gives_the_same_numbers(room, kw):
    whole = _map(room, 10_000, **kw)
    assert whole.fidelity == "bounce"
    assert np.mean(whole.lux_err[whole.grid.inside] > 0) > 0.8  # sampled: randomness
    assert np.all(np.isfinite(whole.lux_err[whole.grid.inside]))
    for chunk, threads in ((7, 1), (1, 2)):
        executor.set_thread_count(threads)
        try:
            part = _map(room, chunk, **kw)
        finally:
            executor.set_thread_count(None)
        assert _same(whole, part), (chunk, threads)
    assert not _same(whole, _map(room, 10_000, **{**kw, "seed": 6}))  # the seed matters


def test_a_point_alone_gets_the_numbers_it_gets_in_the_map(room):
    scene, grid, geo = room
    whole = _map(room, 10_000)
    idx = np.flatnonzero(grid.inside)
    job = MapJob(scene, geo, "bounce", tuple(grid.normal), len(idx), 8, None, 0.1, 5)
    for k in (idx[0], idx[len(idx) // 2], idx[-1]):
        one = predict_chunk(job, grid.points[[k]], np.array([k]))
        assert one.lux[0] == whole.lux[k] and one.lux_err[0] == whole.lux_err[k]


def test_streams_are_the_published_splitmix64():
    # SplitMix64 (Steele et al. 2014) seeded 0 returns f(G) first: 0xe220a8397b1dcdaf
    assert int(mix(np.array([GOLDEN]))[0]) == 0xE220A8397B1DCDAF
    u = uniform(1, np.arange(100_000), 3, 7)
    assert 0.0 <= u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.005
    assert len(np.unique(u)) == len(u)
