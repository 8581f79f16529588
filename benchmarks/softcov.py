"""Does the soft level's ``lux_err`` cover the exact answer? Coverage against exact penumbrae.

A disc lamp (radius a, aimed down from H) over receivers on the floor facing up, and an
occluder in a plane parallel to the lamp: a half-plane (the disc loses a segment) or a disc
(it loses a lens), opaque or a gel, white or coloured lamps; the exact weighted visible
fraction comes from tests/geometry/penumbra_exact.py (closed-form inner integrals, checked
against the closed-form disc). Each case is many receivers at random places in the penumbra
of a few random occluders, each predicted with several seeds at 16, 64 and 256 disc samples
(``rig predict --fidelity soft --samples N``). Printed per case and sample count: the share
of estimates with |lux − exact| ≤ 2·lux_err and ≤ 1·lux_err, and lux_err / RMS error
(mean lux_err over the root-mean-square of the actual errors, pooled over the case's
estimates: 1 is a bar as wide as the typical error; "-" where every error is 0, with the
mean bar as a share of the unshadowed lux).

Cases: half-plane; disc occluder; gel half-plane; coloured lamp behind a disc; coloured lamp
through a gel; a tiny occluder (0.44 % of the disc, rarely hit); a huge lamp (a = 3 m at
2 m); receivers 2 cm under a 3 mm occluder; lit points whose cone passes an occluder's box,
lit points far from any occluder (their bar must stay 0), and the umbra (exact error 0).

Then the cost: a soft prediction with the error formed as now against the plain standard
error of before (patched in), interleaved.

    python benchmarks/softcov.py [--seeds S] [--scenes K] [--targets T] [--caster numpy]
    python benchmarks/softcov.py --speed-only [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from unittest import mock

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from tests.geometry.penumbra_exact import (  # noqa: E402
    AMBER,
    GEL,
    Case,
    coverage,
    estimates,
    scene_of,
)
from twin import sampling  # noqa: E402
from twin.fidelity import predict_at_fidelity  # noqa: E402

CASES = (
    Case("half-plane", "half"),
    Case("disc occluder", "disc", span=(0.0, 0.98)),
    Case("gel half-plane", "half", kt=GEL),
    Case("coloured lamp, disc", "disc", span=(0.0, 0.98), color=AMBER),
    Case("coloured lamp, gel", "half", kt=GEL, color=AMBER),
    Case("tiny occluder", "disc", b=0.02, span=(0.0, 0.8)),
    Case("huge lamp (a = 3 m)", "half", radius=3.0),
    Case("2 cm under occluder", "disc", z_o=(0.02, 0.02), b=0.3, span=(0.0, 0.98)),
    Case("lit, cone near box", "half", span=(1.02, 1.5)),
    Case("lit, nothing near", "half", span=(1.02, 1.5), far=True),
    Case("umbra", "half", span=(-1.5, -1.02)),
)


def measure(case: Case, samples: int, scenes: int, targets: int, seeds: int, caster: str,
            rng_seed: int = 1) -> dict:
    """Coverage at 2 and 1 lux_err, lux_err / RMS error, and seconds, over every estimate."""
    t0 = time.perf_counter()
    err, bar, full = estimates(case, samples, scenes, targets, seeds, caster, rng_seed)
    secs = time.perf_counter() - t0
    bad = ~np.isfinite(bar) | (bar < 0) | ~np.isfinite(err)
    rms = float(np.sqrt(np.mean(err ** 2)))
    return dict(cov2=coverage(err, bar, full, 2.0), cov1=coverage(err, bar, full, 1.0),
                ratio=float(np.mean(bar)) / rms if rms > 1e-9 * full.max() else None,
                bar=float(np.mean(bar / full)), zero_bar=float(np.mean(bar == 0)),
                n=len(err), bad=int(bad.sum()), secs=secs)


def plain_error(seen, *args, **kwargs) -> np.ndarray:
    """The estimator before: the replicates' plain standard error (0 where they agree)."""
    se = seen.est.std(axis=0, ddof=1) / np.sqrt(len(seen.est))
    se[se < 1e-12] = 0.0
    return se


def speed(repeats: int) -> None:
    """Seconds of a soft prediction with the error as it is formed now against the plain
    standard error (the before, patched in), interleaved, best of ``repeats``."""
    rng = np.random.default_rng(3)
    cases = (("penumbra, lit near the edge, umbra", Case("mixed", "half", span=(-1.5, 1.5))),
             ("all lit, cone near a box", Case("lit", "half", span=(1.02, 3.0))))
    print("\nspeed: a soft prediction (2000 receivers, 64 samples) with lux_err as formed now "
          f"against the plain standard error (before); best of {repeats} interleaved repeats")
    print("| receivers | before s | now s | ratio |")
    print("|---|---:|---:|---:|")
    for name, case in cases:
        sc, mesh, _, _ = scene_of(case, rng, 2000)
        best = {"before": np.inf, "now": np.inf}
        for _ in range(repeats):
            for which in ("before", "now"):
                with mock.patch.object(sampling, "soft_error",
                                       plain_error if which == "before" else sampling.soft_error):
                    t0 = time.perf_counter()
                    predict_at_fidelity(sc, mesh, "soft", samples=64)
                    best[which] = min(best[which], time.perf_counter() - t0)
        print(f"| {name} | {best['before']:.3f} | {best['now']:.3f} | "
              f"{best['now'] / best['before']:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8, help="predictions per scene")
    ap.add_argument("--scenes", type=int, default=4, help="random occluders per case")
    ap.add_argument("--targets", type=int, default=25, help="receivers per scene")
    ap.add_argument("--samples", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--caster", default="auto", choices=["auto", "embree", "numpy"])
    ap.add_argument("--speed-only", action="store_true", help="only the cost of the error")
    ap.add_argument("--repeats", type=int, default=7, help="interleaved speed repeats")
    args = ap.parse_args()
    if args.speed_only:
        speed(args.repeats)
        return
    n_est = args.seeds * args.scenes * args.targets
    print(f"soft-shadow lux_err coverage: {n_est} estimates per cell "
          f"({args.scenes} occluders × {args.targets} receivers × {args.seeds} seeds), "
          f"caster {args.caster}, LAMPRIG_NATIVE={os.environ.get('LAMPRIG_NATIVE', 'auto')}")
    head = " | ".join(f"N={n}: ≤2σ / ≤1σ / bar÷RMS" for n in args.samples)
    print(f"| case | {head} |")
    print("|---|" + "---:|" * len(args.samples))
    worst = {n: 1.0 for n in args.samples}
    total = 0.0
    for i, case in enumerate(CASES):
        cells = []
        for n in args.samples:
            r = measure(case, n, args.scenes, args.targets, args.seeds, args.caster, 1 + i)
            worst[n] = min(worst[n], r["cov2"])
            total += r["secs"]
            ratio = (f"- (bar {100 * r['bar']:.2g}% of unshadowed)" if r["ratio"] is None
                     else f"{r['ratio']:.2f}")
            flag = f" ({r['bad']} NaN/inf/neg!)" if r["bad"] else ""
            zero = f", bar 0 in {100 * r['zero_bar']:.0f}%" if r["zero_bar"] > 0 else ""
            cells.append(f"{100 * r['cov2']:.1f}% / {100 * r['cov1']:.1f}% / {ratio}"
                         f"{zero}{flag}")
        print(f"| {case.name} | " + " | ".join(cells) + " |", flush=True)
    print("| **worst case** | " + " | ".join(f"**{100 * worst[n]:.1f}%**"
                                             for n in args.samples) + " |")
    print(f"({total:.1f} s of predictions)")
    speed(args.repeats)


if __name__ == "__main__":
    main()
