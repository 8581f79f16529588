"""The measured-table lamp kernel against the Warn kernel on the same target–lamp pairs.

24 lamps, 2·10^5 targets on the floor, every lamp with a soft cone and barn doors. The same
rig is evaluated twice through the compiled kernel (twin/_native/warn.c): once with each
lamp's distribution a Warn cos^c lobe, once with a measured table (the shipped fixtures and
the tests' real files, Types C with every symmetry) in its place: same positions, aims,
cones, doors, so the same pairs survive the culls. Runs are interleaved (table, Warn, table,
Warn, ...) on one thread, timed in the thread's CPU time (a loaded machine inflates wall
time, not that), and the best of each is compared: goal table ≤ 1.5 × Warn. The numpy
reference path (LAMPRIG_NATIVE=off) is timed once each for scale.

    python benchmarks/photometry.py [--targets N] [--lamps L] [--repeat K]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import twin.direct as kernel  # noqa: E402
from twin import executor  # noqa: E402
from twin.direct import illuminance, pack_lamps  # noqa: E402
from twin.photometry import read_photometry  # noqa: E402
from twin.scene import Doors, Lamp  # noqa: E402

FILES = sorted((ROOT / "configs" / "fixtures").glob("*.ies")) + sorted(
    (ROOT / "tests" / "photometry" / "data").glob("*.ies"))


def make_rigs(n_lamps: int, rng: np.random.Generator) -> tuple[list[Lamp], list[Lamp]]:
    tables = [read_photometry(f) for f in FILES]
    warn, table = [], []
    for i in range(n_lamps):
        pos = rng.uniform([-6, -6, 3], [6, 6, 6])
        at = rng.uniform([-3, -3, 0], [3, 3, 1.5])
        lp = Lamp(name=f"l{i}", position=tuple(pos), aim=tuple(at - pos),
                  intensity_cd=float(rng.uniform(1e3, 2e4)),
                  concentration=float(rng.uniform(1, 40)),
                  cone=math.radians(rng.uniform(25, 60)), cone_soft=math.radians(2.0),
                  doors=Doors(*np.radians([-35, 35, -30, 40]), soft=math.radians(2.0)))
        warn.append(lp)
        table.append(replace(lp, photometry=tables[i % len(tables)]))
    return warn, table


def best(fn, k: int) -> float:
    """The least CPU time [s] of this thread over k runs (the kernel runs inline on one
    thread here: CPU time is what a loaded machine does not inflate, wall time is)."""
    t = []
    for _ in range(k):
        t0 = time.thread_time()
        fn()
        t.append(time.thread_time() - t0)
    return min(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=200_000)
    ap.add_argument("--lamps", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    executor.set_thread_count(1)
    rng = np.random.default_rng(0)
    warn, table = make_rigs(a.lamps, rng)
    p = np.column_stack([rng.uniform(-6, 6, a.targets), rng.uniform(-6, 6, a.targets),
                         np.zeros(a.targets)])
    n = np.tile([0.0, 0.0, 1.0], (a.targets, 1))
    pw, pt = pack_lamps(warn), pack_lamps(table)
    if kernel._C is None:
        sys.exit("the compiled kernel is not built (python setup.py build_ext --inplace)")
    tw, tt = [], []
    for _ in range(a.repeat):  # interleaved
        tt.append(best(lambda: illuminance(p, n, pt), 1))
        tw.append(best(lambda: illuminance(p, n, pw), 1))
    c_kernel = kernel._C
    kernel._C = None
    try:
        nt = best(lambda: illuminance(p[:20000], n[:20000], pt), 1) * a.targets / 20000
        nw = best(lambda: illuminance(p[:20000], n[:20000], pw), 1) * a.targets / 20000
    finally:
        kernel._C = c_kernel
    pairs = a.targets * a.lamps
    print(f"{a.targets} targets x {a.lamps} lamps = {pairs / 1e6:.1f} M pairs; tables from "
          f"{len(FILES)} files")
    print(f"{'model':<8}{'C best [s]':>12}{'M pairs/s':>12}{'numpy [s]':>12}")
    for name, t, tn in (("warn", min(tw), nw), ("table", min(tt), nt)):
        print(f"{name:<8}{t:>12.4f}{pairs / t / 1e6:>12.1f}{tn:>12.3f}")
    print(f"table / warn (C): {min(tt) / min(tw):.2f}x  (goal <= 1.5x)")


if __name__ == "__main__":
    main()
