"""Point-lamp evaluations per second: the full Warn model against a bare inverse-square floor.

10^6 targets × 24 lamps, every lamp with a Warn concentration, a soft-edged cone and barn
doors (half of them with soft doors). The model runs twice: through the compiled kernel
(twin/_native/warn.c, one fused pass per pair) and through the numpy kernel it replaces
(what LAMPRIG_NATIVE=off runs). The floor is a bare numpy evaluation of the cos law and
inverse square alone, E = I max(N·L, 0)/d², on the same arrays, chunked and threaded the same
way (the fair floor), and also as one whole-array numpy expression (what a first try looks
like). Goal: the full model within 3× of the fair floor; the numpy kernel alone
measured 2.75–2.95×, the compiled one is below 1× (the floor is numpy: a fused C pass per pair
does all the Warn terms in less time than numpy takes for the bare cos law's passes).

    python benchmarks/illuminance.py [--targets N] [--lamps L] [--repeat K]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import twin.direct as kernel  # noqa: E402
from twin.direct import CHUNK, illuminance, pack_lamps  # noqa: E402
from twin.scene import Doors, Lamp  # noqa: E402


def make_rig(n_lamps: int, rng: np.random.Generator) -> list[Lamp]:
    lamps = []
    for i in range(n_lamps):
        pos = rng.uniform([-6, -6, 3], [6, 6, 6])
        at = rng.uniform([-3, -3, 0], [3, 3, 1.5])
        soft = math.radians(2.0) if i % 2 else 0.0
        lamps.append(Lamp(
            name=f"l{i}", position=tuple(pos), aim=tuple(at - pos),
            intensity_cd=float(rng.uniform(1e3, 2e4)), concentration=float(rng.uniform(1, 40)),
            cone=math.radians(rng.uniform(15, 40)), cone_soft=math.radians(2.0),
            doors=Doors(*np.radians([-25, 25, -20, 30]), soft=soft)))
    return lamps


def floor_chunked(p: np.ndarray, n: np.ndarray, pos: np.ndarray, i0: np.ndarray) -> np.ndarray:
    out = np.empty(len(p))
    pos_c = np.ascontiguousarray(pos.T)

    def work(s: int) -> None:
        e = min(s + CHUNK, len(p))
        # contiguous components, as the model's kernel uses
        px, py, pz = (np.ascontiguousarray(p[s:e, k])[:, None] for k in range(3))
        nx, ny, nz = (np.ascontiguousarray(n[s:e, k])[:, None] for k in range(3))
        dx = pos_c[0] - px
        dy = pos_c[1] - py
        dz = pos_c[2] - pz
        d2 = dx * dx + dy * dy + dz * dz
        cos = (nx * dx + ny * dy + nz * dz) / np.sqrt(d2)
        out[s:e] = (i0 * np.maximum(cos, 0.0) / d2).sum(axis=1)

    with ThreadPoolExecutor(os.cpu_count() or 1) as ex:
        list(ex.map(work, range(0, len(p), CHUNK)))
    return out


def floor_whole(p: np.ndarray, n: np.ndarray, pos: np.ndarray, i0: np.ndarray) -> np.ndarray:
    d = pos[None, :, :] - p[:, None, :]
    d2 = np.einsum("tlk,tlk->tl", d, d)
    cos = np.einsum("tlk,tk->tl", d, n) / np.sqrt(d2)
    return (i0 * np.maximum(cos, 0.0) / d2).sum(axis=1)


def best_interleaved(fns: list, repeat: int) -> list[float]:
    """Best wall time of each function, the runs interleaved (A B C A B C ...) so that a
    load change on a shared machine hits every candidate alike."""
    times = [[] for _ in fns]
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[i].append(time.perf_counter() - t0)
    return [min(t) for t in times]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=1_000_000)
    ap.add_argument("--lamps", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    rng = np.random.default_rng(1)
    lamps = make_rig(a.lamps, rng)
    pack = pack_lamps(lamps)
    p = np.column_stack([rng.uniform(-5, 5, a.targets), rng.uniform(-5, 5, a.targets),
                         rng.uniform(0, 2, a.targets)])
    n = rng.normal(size=(a.targets, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    i0 = pack.i0 * pack.output
    pairs = a.targets * a.lamps

    compiled = kernel._C

    def full() -> np.ndarray:
        return illuminance(p, n, pack)

    def full_numpy() -> np.ndarray:
        kernel._C = None  # the numpy kernel, as with LAMPRIG_NATIVE=off
        try:
            return illuminance(p, n, pack)
        finally:
            kernel._C = compiled

    names = ["Warn model, C kernel: concentration, soft cone, doors",
             "Warn model, numpy kernel (LAMPRIG_NATIVE=off)",
             "floor: cos law / inverse square, chunked + threaded",
             "floor: cos law / inverse square, whole arrays"]
    fns = [full, full_numpy, lambda: floor_chunked(p, n, pack.pos, i0),
           lambda: floor_whole(p, n, pack.pos, i0)]
    if compiled is None:
        print("twin._native.warn is not built (or LAMPRIG_NATIVE=off): both Warn rows run numpy")
    full()  # warm-up: thread pool, page faults
    full_numpy()
    rows = list(zip(names, best_interleaved(fns, a.repeat), strict=True))
    fair = rows[2][1]
    # the two kernels agree (to rounding) on the benchmark's own rig
    c_sum, np_sum = full(), full_numpy()
    err = float(np.max(np.abs(c_sum - np_sum)) / max(float(np.max(np.abs(np_sum))), 1e-300))
    print(f"{a.targets:,} targets x {a.lamps} lamps = {pairs:,} lamp-target pairs, "
          f"{os.cpu_count()} cores, best of {a.repeat}")
    print(f"{'evaluation':<54} {'seconds':>8} {'M pairs/s':>10} {'x fair floor':>13}")
    for name, t in rows:
        print(f"{name:<54} {t:8.3f} {pairs / t / 1e6:10.1f} {t / fair:13.2f}")
    print(f"C kernel vs numpy kernel: {rows[1][1] / rows[0][1]:.2f}x faster; largest "
          f"difference of the summed lux {err:.1e} of the largest value")
    for name, t in rows[:2]:
        print(f"goal: within 3x of the fair floor -> {name.split(':')[0]}: "
              f"{'met' if t / fair <= 3.0 else 'NOT met'} ({t / fair:.2f}x)")


if __name__ == "__main__":
    main()
