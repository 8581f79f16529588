"""cos^c γ by multiplication against exp(c log cos γ): a whole Warn exponent c against the
next double above it, which takes the exp + log path, on the same rig in the same run.

A whole c in [1, 1024] is evaluated by binary powering (twin/_native/warn_kernel.h
twin_warn_ipow, twin.lamp.whole_power); c' = nextafter(c, ∞) is the same lamp to 16 digits
but goes through exp + log. Two measurements, each interleaved (whole, nudged, whole, ...,
the order alternating), with the load average:

* the direct kernel (twin.direct.illuminance, compiled and numpy): N floor targets × L Warn
  lamps (no cone, doors or flaps, so the cos^c share is as large as it gets), per c;
* the bounce gather (twin.bounce.indirect, compiled) on the cyc room of benchmarks/bounce.py
  (configs/cyc-room.toml: two disc lamps with c = 1), its lamps as configured against
  nudged: the share of exp + log in issue 17's gather.

The ratio nudged / whole (per repeat, by the clock and by CPU time) is the speed-up of the
multiplication path (> 1: faster).

    python benchmarks/warn_power.py [--targets N] [--lamps L] [--repeats R] [--points P]
                                    [--paths S] [--part all|direct|bounce]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import twin.bounce_native as bn  # noqa: E402
import twin.direct as kernel  # noqa: E402
from benchmarks.bounce import ROOT, setup  # noqa: E402
from rig.config import load_config  # noqa: E402
from twin.bounce import indirect  # noqa: E402
from twin.direct import illuminance, pack_lamps  # noqa: E402
from twin.scene import Lamp  # noqa: E402

C_VALUES = (1.0, 2.0, 7.0, 40.0, 1024.0)


def rig(n_lamps: int, c: float) -> list[Lamp]:
    """``n_lamps`` Warn lamps of exponent ``c`` on a ring 4 m up, aimed at the floor."""
    out = []
    for i in range(n_lamps):
        a = 2.0 * math.pi * i / n_lamps
        pos = (3.0 * math.cos(a), 3.0 * math.sin(a), 4.0)
        at = (0.5 * math.cos(a), 0.5 * math.sin(a), 0.0)
        aim = tuple(t - p for t, p in zip(at, pos, strict=True))
        out.append(Lamp(name=f"l{i}", position=pos, aim=aim, intensity_cd=1e4,
                        concentration=c))
    return out


def nudged(lamps: list[Lamp]) -> list[Lamp]:
    """The same lamps with c the next double above (the exp + log path)."""
    return [replace(lp, concentration=float(np.nextafter(lp.concentration, math.inf)))
            for lp in lamps]


def interleaved(fa, fb, repeats: int) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Best clock seconds of fa and fb and the per-repeat ratios t_b / t_a by the clock and
    by the process's CPU time, the two run in alternating order (a b, b a, ...) so that a
    load change hits both alike."""
    ta, tb = [], []
    for k in range(repeats):
        for f, t in ((fa, ta), (fb, tb)) if k % 2 == 0 else ((fb, tb), (fa, ta)):
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            t.append((time.perf_counter() - t0, time.process_time() - c0))
    ta, tb = np.array(ta), np.array(tb)
    return ta[:, 0].min(), tb[:, 0].min(), tb[:, 0] / ta[:, 0], tb[:, 1] / ta[:, 1]


def row(name: str, ta: float, tb: float, clock: np.ndarray, cpu: np.ndarray) -> None:
    print(f"{name:34s}{ta:10.4f}{tb:10.4f}{np.median(clock):8.2f} {clock.min():5.2f}-"
          f"{clock.max():<5.2f}{np.median(cpu):8.2f} {cpu.min():5.2f}-{cpu.max():<5.2f}")


def direct_table(a) -> None:
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(-5, 5, a.targets), rng.uniform(-5, 5, a.targets),
                         np.zeros(a.targets)])
    n = np.tile([0.0, 0.0, 1.0], (a.targets, 1))
    compiled = kernel._C
    for path in ("C", "numpy"):
        if path == "C" and compiled is None:
            print("twin._native.warn is not built: the C rows are skipped")
            continue
        for c in C_VALUES:
            whole, other = pack_lamps(rig(a.lamps, c)), pack_lamps(nudged(rig(a.lamps, c)))
            kernel._C = compiled if path == "C" else None
            try:
                row(f"direct {path:5s} c = {c:g}", *interleaved(
                    lambda w=whole: illuminance(p, n, w),
                    lambda o=other: illuminance(p, n, o), a.repeats))
            finally:
                kernel._C = compiled


def bounce_row(a) -> None:
    if bn.compiled() is None:
        print("twin._native.bounce is not built: the gather row is skipped")
        return
    mesh, pack, pts, nrm, eps, caster, occ = setup(a.points, "cyc")
    lamps = list(load_config(os.path.join(ROOT, "configs", "cyc-room.toml")).scene.lamps)
    other = pack_lamps(nudged(lamps))

    def gather(pk):
        return indirect(pts, nrm, pk, mesh, caster, occ, eps, a.paths, None, 0.01, 0,
                        np.full(len(pts), 300.0))

    cs = ", ".join(f"{lp.concentration:g}" for lp in lamps)
    row(f"bounce gather, cyc room (c = {cs})",
        *interleaved(lambda: gather(pack), lambda: gather(other), a.repeats))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=200_000)
    ap.add_argument("--lamps", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=6)
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--paths", type=int, default=256)
    ap.add_argument("--part", choices=("all", "direct", "bounce"), default="all")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    print(f"{a.targets} floor targets x {a.lamps} Warn lamps; bounce: {a.points} receivers x "
          f"{a.paths} paths; {a.repeats} interleaved repeats")
    print(f"{'':34s}{'whole[s]':>10s}{'nudged[s]':>10s}  nudged / whole: clock (median, "
          f"range), cpu")
    if a.part in ("all", "direct"):
        direct_table(a)
    if a.part in ("all", "bounce"):
        bounce_row(a)
    print(f"load average {load0:.1f}-{os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
