"""The bounce gather's speed against raw embreex on the same rays (issue 17's goal: within
1.5×), and against its numpy reference.

The white cyc room of configs/cyc-room.toml (a 6 × 5 × 3.5 m box of ρ = 0.7, a red plinth,
two disc lamps: 24 triangles, where Embree's traversal costs about as little as building a
ray), or ``--scene dense``: the same room with six grey icospheres of 20 480 triangles each
hung over the floor (123 k triangles: each ray costs Embree more). N receivers on the floor,
``bounces=None`` (unbiased, Russian roulette) with 256 paths each. One recording run
captures every ray array the gather hands to embreex: the path rays (INTERSECT) and the
shadow rays of next-event estimation (OCCLUDED). Then, interleaved, repeats of: the compiled
gather (twin/bounce_native.py), raw embreex on the recorded rays (the same INTERSECT and
OCCLUDED calls on the same arrays, spread over the same threads, all at once: it does not
wait between bounces as the gather must) and the numpy gather. The table gives rays per
second of each and the ratio gather / raw per repeat (median and spread: the machine is
shared), by the clock and by the process's CPU time, with the load average.

    python benchmarks/bounce.py [--scene cyc|dense] [--points N] [--paths S] [--repeats R]
                                [--no-numpy]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import twin.bounce_native as bn  # noqa: E402
from rig.config import load_config  # noqa: E402
from twin import executor  # noqa: E402
from twin.bounce import indirect  # noqa: E402
from twin.direct import pack_lamps  # noqa: E402
from twin.geometry import (  # noqa: E402
    Mesh,
    SurfaceMaterial,
    combine,
    sphere,
    transform_matrix,
    transformed,
)
from twin.raycast import make_caster  # noqa: E402
from twin.shadows import prepare, ray_offset, scene_size  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")


def dense(mesh: Mesh) -> Mesh:
    """``mesh`` with six icospheres (r 0.45 m, 20 480 triangles each, ρ = 0.5) at 1.4 m."""
    grey = SurfaceMaterial((0.5, 0.5, 0.5))
    balls = [transformed(sphere(0.45, 5, grey), transform_matrix(translate=(x, y, 1.4)))
             for x in (-1.8, 0.0, 1.8) for y in (-1.6, 0.0)]
    return combine([mesh, *balls])


def setup(n: int, scene: str = "cyc"):
    cfg = load_config(os.path.join(ROOT, "configs", "cyc-room.toml"))
    mesh = cfg.geometry.mesh if scene == "cyc" else dense(cfg.geometry.mesh)
    pack = pack_lamps(cfg.scene.lamps)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-2.9, 2.9, n), rng.uniform(-2.4, 0.2, n),
                           np.full(n, 0.01)])
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    eps = ray_offset(scene_size(mesh.vertices, pts, pack.pos))
    return mesh, pack, pts, nrm, eps, make_caster(mesh, "embree"), prepare(mesh, "embree")


class Recorder:
    """A caster's stand-in for the gather: its ``raw_run`` keeps every ray array it is
    given (float32, re-centred: exactly what embreex traverses) and passes them on."""

    def __init__(self, caster) -> None:
        self.caster, self.center, self.calls = caster, caster.center, []

    def raw_run(self, o32, d32, dists=None, query="INTERSECT", output=None):
        self.calls.append((o32.copy(), d32.copy(), None if dists is None else dists.copy(),
                           query, output))
        return self.caster.raw_run(o32, d32, **_kw(dists, query, output))


def _kw(dists, query, output) -> dict:
    kw = {"query": query}
    if dists is not None:
        kw["dists"] = dists
    if output is not None:
        kw["output"] = output
    return kw


def record(args, occ):
    """Run the compiled gather once on recording casters: every ray array it casts."""
    paths, shadows = Recorder(args[4]), Recorder(occ.opaque)
    rec = list(args)
    rec[4], rec[5] = paths, replace(occ, opaque=shadows)
    indirect(*rec)
    return paths.calls + shadows.calls


def raw(casters, calls) -> float:
    """Raw embreex on the recorded arrays, the calls spread over the worker threads as the
    gather spreads its blocks."""
    def one(c):
        o32, d32, dists, query, output = c
        casters[query].raw_run(o32, d32, **_kw(dists, query, output))

    for _ in executor.map_ordered(one, calls):
        pass


def timed(fn) -> tuple[float, float]:
    """Clock and CPU seconds of fn()."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", choices=("cyc", "dense"), default="cyc")
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--paths", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-numpy", action="store_true", help="skip the numpy gather")
    a = ap.parse_args()
    if bn.compiled() is None:
        print("twin._native.bounce is not built: python setup.py build_ext --inplace")
        return 1
    mesh, pack, pts, nrm, eps, caster, occ = setup(a.points, a.scene)
    args = (pts, nrm, pack, mesh, caster, occ, eps, a.paths, None, 0.01, 0,
            np.full(len(pts), 300.0))
    calls = record(args, occ)
    n_path = sum(len(c[0]) for c in calls if c[3] == "INTERSECT")
    n_shadow = sum(len(c[0]) for c in calls if c[3] == "OCCLUDED")
    n_rays = n_path + n_shadow
    casters = {"INTERSECT": caster, "OCCLUDED": occ.opaque}

    def numpy_gather():
        keep, bn._C = bn._C, None
        try:
            indirect(*args)
        finally:
            bn._C = keep

    load0 = os.getloadavg()[0]
    rows = []
    for _ in range(a.repeats):
        tc = timed(lambda: indirect(*args))
        tr = timed(lambda: raw(casters, calls))
        tn = (np.nan, np.nan) if a.no_numpy else timed(numpy_gather)
        rows.append((*tc, *tr, *tn))
    r = np.array(rows)
    print(f"{a.scene} ({mesh.n_faces} triangles), load {load0:.1f}-{os.getloadavg()[0]:.1f}: "
          f"{a.points} receivers x {a.paths} paths (auto bounces), "
          f"{executor.thread_count()} threads: {n_path} path rays + {n_shadow} shadow rays = "
          f"{n_rays} rays in {len(calls)} embreex calls")
    print(f"{'':26s}{'best [s]':>10s}{'Mrays/s':>10s}{'best cpu [s]':>14s}")
    for name, col in (("compiled gather", 0), ("raw embreex, same rays", 2),
                      ("numpy gather", 4)):
        best = r[:, col].min()
        print(f"{name:26s}{best:10.3f}{n_rays / best / 1e6:10.2f}{r[:, col + 1].min():14.3f}")
    for what, col in (("clock", 0), ("cpu", 1)):
        ratio = r[:, col] / r[:, col + 2]
        print(f"gather / raw embreex per repeat ({what}): median {np.median(ratio):.2f}, "
              f"range {ratio.min():.2f}-{ratio.max():.2f} (goal <= 1.5)")
    if not a.no_numpy:
        print(f"numpy / compiled gather: median {np.median(r[:, 4] / r[:, 0]):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
