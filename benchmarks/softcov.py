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

    python benchmarks/softcov.py [--seeds S] [--scenes K] [--targets T] [--caster numpy]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from tests.geometry.penumbra_exact import (  # noqa: E402
    lens_fraction,
    polygon_radius,
    segment_fraction,
)
from twin import geometry as g  # noqa: E402
from twin.direct import LUMA  # noqa: E402
from twin.fidelity import predict_at_fidelity  # noqa: E402
from twin.scene import Lamp, Scene, Target  # noqa: E402

H, A, I0 = 2.0, 0.3, 1000.0
SECTIONS = 256
WHITE = (1.0, 1.0, 1.0)
AMBER = (1.0, 0.3, 0.05)
GEL = (0.7, 0.4, 0.1)


@dataclass(frozen=True)
class Case:
    """A scene family: ``kind`` "half" (half-plane) or "disc"; ``radius`` the lamp's [m];
    ``z_o`` the occluder's height range [m]; ``b`` the projected disc radius [m] (disc);
    ``span`` the range of the projected offset, in lamp radii (half: the line's offset s / a;
    disc: the projected centre's distance / (a + b)); ``kt`` the occluder's RGB
    transmittance, ``color`` the lamp's; ``far``: the occluder moved 50 m away."""

    name: str
    kind: str
    radius: float = A
    z_o: tuple[float, float] = (0.6, 1.4)
    b: float = 0.2
    span: tuple[float, float] = (-0.95, 0.95)
    kt: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float] = WHITE
    far: bool = False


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


def scene_of(case: Case, rng: np.random.Generator, n_t: int):
    """A random occluder of the case and ``n_t`` receivers: (Scene, Mesh, exact lux (T,),
    unshadowed lux (T,))."""
    z_o = rng.uniform(*case.z_o)
    k = 1.0 - H / z_o  # receiver p projects an occluder point o (xy) to p k + o H/z_o
    phi = rng.uniform(0.0, 2 * np.pi)
    u = np.array([np.cos(phi), np.sin(phi)])
    w = np.array([-u[1], u[0]])
    mat = g.SurfaceMaterial(reflectance=(0.0,) * 3, transmittance=case.kt)
    a = case.radius
    if case.kind == "half":
        s = rng.uniform(*case.span, n_t) * a  # the projected line's offset from the centre
        xy = (s / k)[:, None] * u + rng.uniform(-0.3, 0.3, n_t)[:, None] * w * abs(1 / k)
        mesh = g.transformed(g.transformed(g.quad((40.0, 40.0), mat), g.transform_matrix(
            (20.0, 0.0, 0.0))), g.transform_matrix((0.0, 0.0, z_o), (0, 0, np.degrees(phi))))
        frac = segment_fraction(a, H, xy, np.broadcast_to(u, (n_t, 2)), s)
    else:
        b = case.b * z_o / H
        bp = polygon_radius(b, SECTIONS) * H / z_o  # projected radius (the polygon's area)
        dist = rng.uniform(*case.span, n_t) * (a + bp)
        ang = rng.uniform(0, 2 * np.pi, n_t)
        m = dist[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        xy = m / k
        mesh = g.transformed(g.disc(b, SECTIONS, mat), g.transform_matrix((0.0, 0.0, z_o)))
        frac = lens_fraction(a, H, xy, m, np.full(n_t, bp))
    if case.far:
        mesh = g.transformed(mesh, g.transform_matrix((50.0, 50.0, 0.0)))
        frac = np.zeros(n_t)
    lamp = Lamp("disc", (0.0, 0.0, H), (0.0, 0.0, -1.0), I0, color=case.color, radius_m=a)
    sc = Scene((lamp,), tuple(Target(f"t{i}", (float(x), float(y), 0.0))
                              for i, (x, y) in enumerate(xy)))
    direct = predict_at_fidelity(sc, None, "direct")
    vis = 1.0 - (1.0 - np.asarray(case.kt))[None] * frac[:, None]  # (T, 3)
    rgb = np.asarray(case.color) / (np.asarray(case.color) @ LUMA)  # the lamp's normalised tint
    exact = direct.per_lamp[:, 0] * ((rgb[None] * vis) @ LUMA)
    return sc, mesh, exact, direct.lux


def measure(case: Case, samples: int, scenes: int, targets: int, seeds: int, caster: str,
            rng_seed: int = 1) -> dict:
    """Coverage at 2 and 1 lux_err, lux_err / RMS error, and seconds, over every estimate."""
    rng = np.random.default_rng(rng_seed)
    err, bar, scale = [], [], []
    t0 = time.perf_counter()
    for _ in range(scenes):
        sc, mesh, exact, full = scene_of(case, rng, targets)
        for seed in range(seeds):
            p = predict_at_fidelity(sc, mesh, "soft", samples=samples, seed=seed,
                                    caster=caster)
            err.append(p.lux - exact)
            bar.append(p.lux_err)
            scale.append(full)
    secs = time.perf_counter() - t0
    err, bar, scale = map(np.concatenate, (err, bar, scale))
    slack = 1e-12 * scale  # rounding of the oracle where the answer is exactly 0 or 1
    rel_bar = float(np.mean(bar / scale))
    bad = ~np.isfinite(bar) | (bar < 0) | ~np.isfinite(err)
    rms = float(np.sqrt(np.mean(err ** 2)))
    return dict(cov2=float(np.mean(np.abs(err) <= 2 * bar + slack)),
                cov1=float(np.mean(np.abs(err) <= bar + slack)),
                ratio=float(np.mean(bar)) / rms if rms > 1e-9 * scale.max() else None,
                bar=rel_bar, zero_bar=float(np.mean(bar == 0)), n=len(err),
                bad=int(bad.sum()), secs=secs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8, help="predictions per scene")
    ap.add_argument("--scenes", type=int, default=4, help="random occluders per case")
    ap.add_argument("--targets", type=int, default=25, help="receivers per scene")
    ap.add_argument("--samples", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--caster", default="auto", choices=["auto", "embree", "numpy"])
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
