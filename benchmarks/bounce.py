"""The bounce gather's speed against raw embreex on the same rays (issue 17's goal: within
1.5×), and against its numpy reference.

The white cyc room of configs/cyc-room.toml (a 6 × 5 × 3.5 m box of ρ = 0.7, a red plinth,
two disc lamps: 24 triangles, where Embree's traversal costs about as little as building a
ray), or ``--scene dense``: the same room with six grey icospheres of 20 480 triangles each
hung over the floor (123 k triangles: each ray costs Embree more). N receivers on the floor,
``bounces=None`` (unbiased, Russian roulette) with 256 paths each.

One recording run of the gather through embreex (``DIRECT = False``) captures every ray
array it hands to embreex: the path rays (INTERSECT) and the shadow rays of next-event
estimation (OCCLUDED). The compiled gather proper traces in Embree from C
(twin/_native/embree_direct.h); a counting run checks that it traces the same number of rays
and gives the same numbers bit for bit (the same rays, so the same answers). Then,
interleaved, repeats of:

- the compiled gather (twin/bounce_native.py, Embree from C);
- the compiled gather through embreex (the recording's path, for the record);
- raw embreex on the recorded rays: the same INTERSECT and OCCLUDED calls on the same
  arrays, spread over the same threads, all at once (it does not wait between bounces as a
  gather must): issue 17's baseline;
- raw Embree from C on the recorded arrays (``embree_raw``: the traversal and nothing else,
  no Python, no output arrays), one ray at a time and in packets of 16 as the gather traces
  them (rtcIntersect16, rtcOccluded16): what its rays cost at the least;
- the numpy gather.

The table gives rays per second of each and the ratios per repeat (median and spread: the
machine is shared), by the clock and by the process's CPU time, with the load average.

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


def raw_c(scenes, calls, packets: bool) -> None:
    """Raw Embree from C on the recorded arrays (``embree_raw``), spread over the threads,
    in packets of 16 or one ray at a time."""
    none = np.zeros(0, np.float32)
    was = bn.compiled().embree_packets(packets)

    def one(c):
        o32, d32, dists, query, _ = c
        bn.compiled().embree_raw(scenes[query], o32, d32, none if dists is None else dists,
                                 query == "OCCLUDED")

    try:
        for _ in executor.map_ordered(one, calls):
            pass
    finally:
        bn.compiled().embree_packets(was)


class Counting:
    """The compiled kernels, counting the rays the direct passes trace."""

    def __init__(self, c) -> None:
        self.c, self.path, self.shadow = c, 0, 0

    def __getattr__(self, name):
        return getattr(self.c, name)

    def trace(self, scene, o, d, alive, *rest):
        self.path += len(alive)
        return self.c.trace(scene, o, d, alive, *rest)

    def nee_trace(self, *args):
        k = self.c.nee_trace(*args)
        self.shadow += k
        return k


def counted(args) -> tuple[object, int, int]:
    """The direct gather once, with the rays it traced (path, shadow)."""
    keep = bn._C
    bn._C = Counting(keep)
    try:
        res = indirect(*args)
        return res, bn._C.path, bn._C.shadow
    finally:
        bn._C = keep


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
    scenes = {"INTERSECT": bn.direct_scene(caster), "OCCLUDED": bn.direct_scene(occ.opaque)}
    if scenes["INTERSECT"] is None or scenes["OCCLUDED"] is None:
        print("Embree is not bound from C (bn.embree_library() found no libembree4)")
        return 1
    bn.DIRECT = False
    calls = record(args, occ)
    via_ref = indirect(*args)
    bn.DIRECT = True
    direct_ref, c_path, c_shadow = counted(args)
    n_path = sum(len(c[0]) for c in calls if c[3] == "INTERSECT")
    n_shadow = sum(len(c[0]) for c in calls if c[3] == "OCCLUDED")
    n_rays = n_path + n_shadow
    same = all(np.array_equal(getattr(direct_ref, k), getattr(via_ref, k))
               for k in ("rgb", "rgb_err", "rgb_tail"))
    casters = {"INTERSECT": caster, "OCCLUDED": occ.opaque}

    def via_embreex():
        bn.DIRECT = False
        try:
            indirect(*args)
        finally:
            bn.DIRECT = True

    def numpy_gather():
        keep, bn._C = bn._C, None
        try:
            indirect(*args)
        finally:
            bn._C = keep

    load0 = os.getloadavg()[0]
    rows = []
    for _ in range(a.repeats):
        row = [*timed(lambda: indirect(*args)), *timed(via_embreex),
               *timed(lambda: raw(casters, calls)),
               *timed(lambda: raw_c(scenes, calls, False)),
               *timed(lambda: raw_c(scenes, calls, True))]
        row += [np.nan, np.nan] if a.no_numpy else [*timed(numpy_gather)]
        rows.append(row)
    r = np.array(rows)
    print(f"{a.scene} ({mesh.n_faces} triangles), load {load0:.1f}-{os.getloadavg()[0]:.1f}: "
          f"{a.points} receivers x {a.paths} paths (auto bounces), "
          f"{executor.thread_count()} threads: {n_path} path rays + {n_shadow} shadow rays = "
          f"{n_rays} rays in {len(calls)} embreex calls")
    print(f"Embree from C: {c_path} path rays + {c_shadow} lit pairs' shadow rays "
          f"({c_path + c_shadow - n_rays:+d} against the recording); numbers "
          f"{'the same bits as' if same else 'DIFFERENT from'} the embreex path")
    print(f"{'':34s}{'best [s]':>10s}{'Mrays/s':>10s}{'best cpu [s]':>14s}")
    names = ("compiled gather (Embree from C)", "compiled gather through embreex",
             "raw embreex, same rays", "raw Embree from C, one by one",
             "raw Embree from C, packets of 16", "numpy gather")
    for i, name in enumerate(names):
        best = r[:, 2 * i].min()
        print(f"{name:34s}{best:10.3f}{n_rays / best / 1e6:10.2f}{r[:, 2 * i + 1].min():14.3f}")
    for label, num, den in (("gather / raw embreex (goal <= 1.5)", 0, 4),
                            ("gather / raw Embree from C, packets", 0, 8),
                            ("gather through embreex / raw embreex", 2, 4)):
        for what, off in (("clock", 0), ("cpu", 1)):
            ratio = r[:, num + off] / r[:, den + off]
            print(f"{label} ({what}): median {np.median(ratio):.2f}, "
                  f"range {ratio.min():.2f}-{ratio.max():.2f}")
    if not a.no_numpy:
        print(f"numpy / compiled gather: median {np.median(r[:, 10] / r[:, 0]):.2f}")
    return 0 if same and c_path == n_path else 1


if __name__ == "__main__":
    sys.exit(main())
