"""Benchmark of the planner: variable projection vs. a naive all-parameter search.

A rig of L lamps (a grid 5 m up, Warn beams, hard-edged cones and four barn doors each, all
movable) over T targets: 80% on the acting area (500 lx wished, a uniformity group), 20% on
the cyc wall behind (spill ≤ 30 lx, hard). Reported: time to solution and the objective
reached (Σ soft φ² + 1e6 Σ hard φ², same soft-edge model for both), for

* plan      — twin.plan.plan: exact output solve inside L-BFGS-B over the geometry
              (analytic envelope gradient), 3 deterministic starts × 3 softness stages,
              then snapping and the exact final solve;
* baseline  — scipy.optimize.minimize (L-BFGS-B) over outputs and geometry at once with
              numeric (2-point) gradients, from the same start, until it converges or
              has run --baseline-factor times the planner's time; the time at which it
              first reaches the planner's objective is reported;

in the same run, and how the planner's time grows with lamps and with targets.

    python benchmarks/plan.py            # full table (about 10 minutes on 2 busy cores)
    python benchmarks/plan.py --quick    # smaller sizes
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.optimize import minimize

from twin.plan import Brief, LampFreedom, LuxWish, Spill, Uniformity, plan
from twin.plan.matrix import contribution_matrix
from twin.plan.search import Problem
from twin.plan.solve import hinge
from twin.scene import Doors, Lamp, Scene, Target

DOORS = tuple((math.radians(a), math.radians(b)) for a, b in
              ((-50, 0), (0, 50), (-50, 0), (0, 50)))
CONE = (math.radians(8.0), math.radians(40.0))


def rig(n_lamps: int, n_targets: int) -> tuple[Scene, Brief]:
    rng = np.random.default_rng(7)
    cols = int(math.ceil(math.sqrt(n_lamps * 1.5)))
    lamps = []
    for i in range(n_lamps):
        gx, gy = i % cols, i // cols
        pos = (-6.0 + 12.0 * (gx + 0.5) / cols, -5.0 + 2.5 * gy, 5.0)
        at = (0.6 * pos[0] + rng.uniform(-0.5, 0.5), 0.5 * pos[1] + rng.uniform(-0.5, 0.5), 0)
        lamps.append(Lamp(name=f"L{i:02d}", position=pos,
                          aim=tuple(np.subtract(at, pos)), intensity_cd=20000.0,
                          concentration=6.0, cone=math.radians(30.0), doors=Doors(),
                          level=0.5))
    n_floor = int(0.8 * n_targets)
    nx = int(math.ceil(math.sqrt(n_floor * 4 / 3)))
    targets, wishes = [], []
    for k in range(n_floor):
        x = -4.0 + 8.0 * ((k % nx) + 0.5) / nx
        y = -3.0 + 6.0 * ((k // nx) + 0.5) / math.ceil(n_floor / nx)
        targets.append(Target(f"f{k}", (x, y, 0.0)))
        wishes.append(LuxWish(f"f{k}", 500.0))
    n_wall = n_targets - n_floor
    for k in range(n_wall):
        x = -6.0 + 12.0 * ((k % 40) + 0.5) / 40
        z = 0.2 + 3.0 * ((k // 40) + 0.5) / max(1, math.ceil(n_wall / 40))
        targets.append(Target(f"w{k}", (x, 6.0, z), normal=(0.0, -1.0, 0.0)))
    wishes.append(Spill("cyc", tuple(f"w{k}" for k in range(n_wall)), 30.0))
    group = tuple(f"f{k}" for k in range(0, n_floor, max(1, n_floor // 48)))
    wishes.append(Uniformity("centre", group, 0.6))
    brief = Brief(wishes=tuple(wishes),
                  lamps=tuple(LampFreedom(lp.name, cone=CONE, doors=DOORS) for lp in lamps))
    return Scene(tuple(lamps), tuple(targets)), brief


def objective(pb: Problem, theta: np.ndarray, o: np.ndarray) -> float:
    """Σ (mult φ)² at (θ, o) with the planning soft edges (the search's model)."""
    A = contribution_matrix(pb.lamps_at(theta, pb.brief.plan_soft), pb.probes)
    M, d = pb.rows.system(A, pb.probes.ambient)
    ph = pb.mult * hinge(M @ o - d, pb.rows.kind)
    return float(ph @ ph)


def run_plan(scene: Scene, brief: Brief) -> tuple[float, float, object]:
    t0 = time.perf_counter()
    res = plan(scene, brief)
    dt = time.perf_counter() - t0
    pb = Problem(scene, brief)
    theta = theta_of(pb, res.settings)
    A = contribution_matrix(pb.lamps_at(theta, brief.plan_soft), pb.probes)
    o, _ = pb.solve_outputs(A, exact=False)
    return dt, objective(pb, theta, o), res


def theta_of(pb: Problem, settings: dict) -> np.ndarray:
    out = []
    for k in pb.knobs:
        st = settings[pb.scene.lamps[k.lamp].name]
        out.append(st.cone if k.field == "cone" else st.doors.limits()[k.index])
    return np.array(out)


def run_baseline(scene: Scene, brief: Brief, seconds: float, target: float,
                 ) -> tuple[float, float, float | None, int, str]:
    """minimize over (outputs, geometry) with 2-point numeric gradients, from the planner's
    first start. Returns total time, best objective, time at which it first reached
    ``target`` (None if never), iterations and scipy's message."""
    pb = Problem(scene, brief)
    n_o = int(pb.free.sum())
    x0 = np.concatenate([np.clip(pb.o0[pb.free], pb.lb, pb.ub), pb.theta0])
    bounds = list(zip(pb.lb, pb.ub, strict=True)) + [(k.lo, k.hi) for k in pb.knobs]
    t0 = time.perf_counter()
    best: dict = {"f": math.inf, "hit": None}

    class Out(Exception):
        pass

    def f(x: np.ndarray) -> float:
        o = pb.o0.copy()
        o[pb.free] = x[:n_o]
        val = objective(pb, x[n_o:], o)
        now = time.perf_counter() - t0
        best["f"] = min(best["f"], val)
        if best["hit"] is None and val <= target * (1 + 1e-6):
            best["hit"] = now
        if now > seconds:
            raise Out
        return val

    try:
        res = minimize(f, x0, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": 100000, "maxfun": 10**8})
        msg, nit = str(res.message), int(res.nit)
    except Out:
        msg, nit = f"stopped at the time cap {seconds:.0f} s", -1
    return time.perf_counter() - t0, best["f"], best["hit"], nit, msg


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes")
    ap.add_argument("--baseline-factor", type=float, default=12.0,
                    help="stop the baseline after this many times the planner's time")
    args = ap.parse_args()
    n_l, n_t = (12, 500) if args.quick else (24, 2000)
    scene, brief = rig(n_l, n_t)
    print(f"rig: {n_l} lamps (cone + 4 doors + level each: {6 * n_l} parameters), "
          f"{n_t} targets ({len(brief.wishes)} wishes)")
    t_p, f_p, res = run_plan(scene, brief)
    cap = args.baseline_factor * t_p
    t_b, f_b, hit, nit_b, msg_b = run_baseline(scene, brief, cap, f_p)
    print()
    print(f"{'method':<10} {'time s':>9} {'objective':>12}  notes")
    print(f"{'plan':<10} {t_p:>9.2f} {f_p:>12.6g}  {res.nit} outer iterations, "
          f"{res.nfev} light evaluations")
    print(f"{'baseline':<10} {t_b:>9.2f} {f_b:>12.6g}  {msg_b[:70]}")
    reach = (f"reached the plan's objective after {hit:.1f} s: speed-up {hit / t_p:.1f}x"
             if hit is not None else
             f"never reached the plan's objective within {t_b:.0f} s: speed-up > "
             f"{t_b / t_p:.1f}x at an equal objective")
    print(f"baseline {reach}; objective plan/baseline {f_p / f_b if f_b else math.inf:.3g}")
    print()
    print("growth of the planner's time")
    print(f"{'lamps':>6} {'targets':>8} {'time s':>8} {'ms/eval':>11} {'outer its':>9} "
          f"{'objective':>12}")
    sizes = ([(6, n_t), (12, n_t), (n_l, n_t)] +
             [(n_l, t) for t in ((250, 1000) if args.quick else (500, 1000, 4000))])
    for lamps, targets in sizes:
        if (lamps, targets) == (n_l, n_t):
            t, fv, r = t_p, f_p, res
        else:
            t, fv, r = run_plan(*rig(lamps, targets))
        print(f"{lamps:>6} {targets:>8} {t:>8.2f} {1e3 * t / max(r.nfev, 1):>11.2f} "
              f"{r.nit:>9} {fv:>12.6g}")


if __name__ == "__main__":
    main()
