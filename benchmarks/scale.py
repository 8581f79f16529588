"""Maps at scale on Dask (issue 17): time against points in this process and on local:1 and
local:2, Dask's overhead per task and per chunk, the chunk that hides it, the efficiency of
2 workers on 2 cores, and a projection of a 10⁶-point bounce map on 8, 32 and 128 workers.

The arena of configs/arena.toml. Point counts 10³…10⁵ at the shadows level (a cheap point:
what is left is the overhead) on rectangle grids of the arena floor; the bounce level's cost
per point measured in this process on a small grid (``--tolerance``, 2 % by default). A
cluster is started once per worker count (its start-up reported apart) and kept for its
maps; every map sends its job once per worker. The machine is shared: each figure is the
best of ``--repeats``, the in-process and cluster runs interleaved.

The efficiency of 2 workers (one thread each) on 2 cores is local:1's time over twice
local:2's on the same bounce map, the two interleaved. By default that map is the small
``--bounce-points`` grid in 8 tasks (seconds: start-up noise and one slow task weigh in).
``--efficiency-seconds S`` sizes the map from the measured cost per point so that local:1
takes about S s (60 or more for a figure to trust, on a quiet machine), in 32 tasks;
``--efficiency-only`` then skips the shadows-level sweeps (no projection).

    python benchmarks/scale.py [--points 1000,10000,100000] [--repeats 2] [--bounce-points 64]
                               [--efficiency-seconds 60 [--efficiency-only]]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from distributed import Client, LocalCluster  # noqa: E402

from rig import api  # noqa: E402
from rig.config import load_config  # noqa: E402
from twin.cluster import dask_runner  # noqa: E402
from twin.maps import grid_illuminance, rectangle_grid  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
CORNER, U, V = (-23.0, -15.0, 0.0), (46.0, 0.0, 0.0), (0.0, 23.0, 0.0)


def floor(n: int):
    """A rectangle grid of about n points on the arena's open floor."""
    return rectangle_grid(f"floor-{n}", CORNER, U, V, math.sqrt(46.0 * 23.0 / n))


def timed(fn, *args, **kw) -> float:
    t = time.perf_counter()
    fn(*args, **kw)
    return time.perf_counter() - t


def start(workers: int):
    t = time.perf_counter()
    lc = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=":0")
    client = Client(lc)
    client.wait_for_workers(workers)
    return lc, client, time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", default="1000,10000,100000")
    ap.add_argument("--chunks", default="64,256,1024,4096")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--bounce-points", type=int, default=64)
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--efficiency-seconds", type=float, default=0.0,
                    help="size the efficiency map so local:1 takes about this long [s]")
    ap.add_argument("--efficiency-only", action="store_true",
                    help="only the bounce cost and the 2-worker efficiency")
    a = ap.parse_args()
    cfg = load_config(os.path.join(ROOT, "configs", "arena.toml"))
    scene, geo = api.scene_at(cfg, None), cfg.geometry
    sizes = [int(x) for x in a.points.split(",")]
    chunks = [int(x) for x in a.chunks.split(",")]
    cores = len(os.sched_getaffinity(0))

    def run(grid, level, runner=None, chunk=2048, **kw):
        return grid_illuminance(scene, grid, geo, level, samples=16, seed=0, chunk=chunk,
                                runner=runner, **kw)

    # the bounce level's cost per point, in this process
    g_b = floor(a.bounce_points)
    n_b = int(g_b.inside.sum())
    t_b = min(timed(run, g_b, "bounce", tolerance=a.tolerance)
              for _ in range(a.repeats))
    c_bounce = t_b / n_b
    clusters = {w: start(w) for w in (1, 2)}
    rows, per_chunk, npts = [], [], 0
    if not a.efficiency_only:
        rows, per_chunk, npts = sweeps(a, run, clusters, sizes, chunks, cores)
    eff = efficiency(a, run, clusters, g_b, c_bounce, cores)
    for lc, client, _ in clusters.values():
        client.close()
        lc.close()
    report(a, rows, per_chunk, clusters, (c_bounce, n_b, t_b, eff), cores, npts)
    return 0


def sweeps(a, run, clusters, sizes, chunks, cores):
    """The shadows level against points (in-process, local:1, local:2) and by chunk size."""
    rows = []
    for n in sizes:
        g = floor(n)
        npts = int(g.inside.sum())
        best = {"here": math.inf, 1: math.inf, 2: math.inf}
        for _ in range(a.repeats):
            best["here"] = min(best["here"], timed(run, g, "shadows"))
            for w in (1, 2):
                runner = dask_runner(clusters[w][1], max(1, cores // w))
                best[w] = min(best[w], timed(run, g, "shadows", runner))
        rows.append((npts, best["here"], best[1], best[2]))
    g = floor(sizes[min(1, len(sizes) - 1)])
    npts = int(g.inside.sum())
    per_chunk = []
    for c in chunks:
        runner = dask_runner(clusters[1][1], cores)
        t = min(timed(run, g, "shadows", runner, chunk=c) for _ in range(a.repeats))
        per_chunk.append((c, math.ceil(npts / c), t))
    return rows, per_chunk, npts


def efficiency(a, run, clusters, g_b, c_bounce, cores):
    """(points, tasks, best local:1 [s], best local:2 [s]) of the bounce map on one thread
    per worker, the two interleaved (see the module notes)."""
    g, tasks = g_b, 8
    if a.efficiency_seconds > 0:  # one core's seconds per point ~ c_bounce x cores
        g, tasks = floor(int(a.efficiency_seconds / (c_bounce * cores)) + 1), 32
    n = int(g.inside.sum())
    chunk = max(1, math.ceil(n / tasks))
    best = {1: math.inf, 2: math.inf}
    for _ in range(a.repeats):
        for w in (1, 2):
            best[w] = min(best[w], timed(run, g, "bounce", dask_runner(clusters[w][1], 1),
                                         chunk=chunk, tolerance=a.tolerance))
    return n, math.ceil(n / chunk), best[1], best[2]


def report(a, rows, per_chunk, clusters, bounce, cores, npts) -> None:
    c_bounce, n_b, t_b, (n_e, k_e, t1, t2) = bounce
    print(f"arena, {cores} cores, load {os.getloadavg()[0]:.1f}; cluster start-up: local:1 "
          f"{clusters[1][2]:.1f} s, local:2 {clusters[2][2]:.1f} s (not in the times below)")
    o_task = report_sweeps(rows, per_chunk, npts) if rows else None
    print(f"\nbounce level (tolerance {a.tolerance:g}) in this process: {c_bounce * 1e3:.1f} ms "
          f"per point ({n_b} points, {t_b:.1f} s on all cores)")
    eff = t1 / (2 * t2)
    print(f"bounce map of {n_e} points in {k_e} tasks, one thread per worker: local:1 "
          f"{t1:.1f} s, local:2 {t2:.1f} s: efficiency of 2 workers on 2 cores {eff:.2f} "
          f"(local:1 / (2 x local:2))")
    if o_task is None:
        return
    hide = o_task / (0.05 * c_bounce) if c_bounce > 0 else math.inf
    print(f"a chunk of >= {math.ceil(hide)} bounce points keeps the task overhead under 5 % "
          f"of its work")
    c_core = c_bounce * cores  # one core's seconds per bounce point (conservative)
    print(f"\nprojection, 10^6 bounce points, one core per worker ({c_core:.2f} s per point "
          f"and core), chunk 2048 (489 tasks), efficiency {eff:.2f}, start-up as local:2:")
    for w in (8, 32, 128):
        t = 1e6 * c_core / (w * eff) + 489 * o_task / min(w, 489) + clusters[2][2]
        print(f"  {w:4d} workers: {t / 3600:.2f} h ({t:.0f} s)")


def report_sweeps(rows, per_chunk, npts) -> float:
    """Print the shadows-level tables; the overhead per task [s] (the chunk fit's slope)."""
    print("shadows level:")
    print(f"{'points':>8s}{'in-process [s]':>16s}{'local:1 [s]':>13s}{'local:2 [s]':>13s}"
          f"{'local:1 - here':>16s}")
    for n, here, one, two in rows:
        print(f"{n:8d}{here:16.2f}{one:13.2f}{two:13.2f}{one - here:16.2f}")
    print("(in-process on all cores; local:1 one worker on all cores; local:2 two workers on "
          "one core each; chunk 2048)")
    tasks = np.array([k for _, k, _ in per_chunk], float)
    times = np.array([t for _, _, t in per_chunk])
    slope, icpt = np.polyfit(tasks, times, 1)
    print(f"\n{npts} points on local:1 by chunk size (the overhead per task is the slope):")
    print(f"{'chunk':>8s}{'tasks':>8s}{'time [s]':>10s}")
    for c, k, t in per_chunk:
        print(f"{c:8d}{k:8d}{t:10.2f}")
    o_task = max(slope, 0.0)
    print(f"overhead per task {1e3 * o_task:.1f} ms (fit: {icpt:.2f} s + tasks x slope)")
    return o_task


if __name__ == "__main__":
    sys.exit(main())
