"""Benchmark of the planner: today's planner against the one it replaced, in the same run.

A rig of L lamps (a grid 5 m up, Warn beams, hard-edged cones and four barn doors each, all
movable) over T targets: 80% on the acting area (500 lx wished, a uniformity group), 20% on
the cyc wall behind (spill ≤ 30 lx, hard); and configs/studio-set.toml as a live console
plans it (the config loaded once, then one library call per plan, with its set's shadows).

* new       — twin.plan.plan as it is in this tree;
* before    — the planner of commit --before (default 681ccb1, the last one before the
              speed-up), extracted from git into a temporary package and run on the same
              kernels, interleaved with the new one (before, new, new, before, ...);

Reported per case: the median time of each over --repeat runs and their ratio; the objective
each reached (``fun``: Σ soft φ² at the final, snapped settings with the real edges, and
``search``: Σ (m φ)² at the final geometry with the search's soft edges and the best
outputs, the same function for both); outer iterations and light evaluations; and the cost of
one light evaluation (the matrix A(θ) and its knob derivatives) against the Warn kernel's
time for the same (probe, lamp) pairs.

``--naive`` adds the old comparison: scipy.optimize.minimize (L-BFGS-B) over outputs and
geometry at once with numeric gradients, from the same start, for up to --naive-factor times
the planner's time (minutes).

    python benchmarks/plan.py            # 24 × 2000, 12 × 500, studio-set (a few minutes)
    python benchmarks/plan.py --quick    # 12 × 500 and studio-set only
"""

from __future__ import annotations

import argparse
import importlib
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from twin.blas import one_blas_thread
from twin.direct import pack_lamps, unit_contributions
from twin.plan import Brief, LampFreedom, LuxWish, Spill, Uniformity, plan
from twin.plan.matrix import contribution_matrix
from twin.plan.search import Problem
from twin.plan.solve import hinge
from twin.scene import Doors, Lamp, Scene, Target
from twin.setcache import forget

ROOT = Path(__file__).resolve().parent.parent
DOORS = tuple((math.radians(a), math.radians(b)) for a, b in
              ((-50, 0), (0, 50), (-50, 0), (0, 50)))
CONE = (math.radians(8.0), math.radians(40.0))
BEFORE = "681ccb1"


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


#: where names the planner before imported from twin modules live now (tried in order)
HOMES = ("twin.direct", "twin.prediction", "twin.illuminance")


def rehome(line: str) -> str:
    """``from twin.illuminance import a, b`` of an older tree, pointed at the modules that
    hold those names in this one (the twin has been split since)."""
    head, _, names = line.partition(" import ")
    if not head.startswith("from twin.") or head.startswith("from twin.plan") or \
            names.strip().startswith("("):
        return line
    module = head[len("from "):]
    try:
        if all(hasattr(importlib.import_module(module), n.strip()) for n in names.split(",")):
            return line
    except ImportError:
        pass
    out = []
    for n in (x.strip() for x in names.split(",")):
        for home in HOMES:
            try:
                if hasattr(importlib.import_module(home), n):
                    out.append(f"from {home} import {n}")
                    break
            except ImportError:
                continue
        else:
            raise ImportError(f"the planner before imports {n} from {module}: not found now")
    return "; ".join(out)


def load_before(commit: str):
    """The planner package twin.plan of ``commit``, imported as its own package (its brief
    module is today's, so that both planners read the same Brief objects; names that have
    moved between twin modules since are imported from where they are now)."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", commit,
                            "twin/plan/"], check=True, capture_output=True, text=True).stdout
    name = f"twin_plan_{commit[:7]}"
    pkg = Path(tempfile.mkdtemp(prefix="plan-before-")) / name
    pkg.mkdir()
    for path in files.split():
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{path}"],
                              check=True, capture_output=True, text=True).stdout
        text = "\n".join(rehome(ln) for ln in text.splitlines()) + "\n"
        text = text.replace("twin.plan.brief", "TWIN_PLAN_BRIEF").replace("twin.plan.", f"{name}.")
        (pkg / Path(path).name).write_text(text.replace("TWIN_PLAN_BRIEF", "twin.plan.brief"))
    sys.path.insert(0, str(pkg.parent))
    return importlib.import_module(name)


def search_objective(pb: Problem, settings: dict) -> float:
    """Σ (mult φ)² at the settings' geometry with the search's soft edges and the best
    (penalised) outputs there: the function both planners' searches minimise."""
    theta = np.array([settings[pb.scene.lamps[k.lamp].name].cone if k.field == "cone" else
                      settings[pb.scene.lamps[k.lamp].name].doors.limits()[k.index]
                      for k in pb.knobs])
    A = contribution_matrix(pb.lamps_at(theta, pb.brief.plan_soft), pb.probes)
    pb._x = np.clip(pb.o0[pb.free], pb.lb, pb.ub)
    o, _ = pb.solve_outputs(A, exact=False)
    M, d = pb.rows.system(A, pb.probes.ambient)
    ph = pb.mult * hinge(M @ o - d, pb.rows.kind)
    return float(ph @ ph)


def best_of(fn: Callable[[], object], n: int = 20) -> float:
    """The shortest of ``n`` timed calls of ``fn`` [s]."""
    out = math.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def light_cost(scene: Scene, brief: Brief) -> tuple[float, float, int]:
    """One light evaluation of the search (A(θ) and its knob derivatives) [s], the Warn
    kernel's time for the same (probe, lamp) pairs [s], and the number of pairs."""
    pb = Problem(scene, brief)
    theta = pb.theta0
    pack = pack_lamps(pb.lamps_at(theta, brief.plan_soft))
    with one_blas_thread():
        t_eval = best_of(lambda: pb.matrix(theta, brief.plan_soft, grad=True))
    t_kernel = best_of(lambda: unit_contributions(pb.probes.points, pb.probes.normals, pack))
    return t_eval, t_kernel, pb.probes.n * len(scene.lamps)


def studio_case() -> tuple[Callable, Callable, Callable]:
    """configs/studio-set.toml: (new planner, old planner, cold new planner) calls; the new
    one through the front door ``rig.plan(cfg)``, as the console calls it."""
    import rig

    cfg = rig.load(ROOT / "configs" / "studio-set.toml")

    def new():
        return rig.plan(cfg).result

    def cold():
        forget()
        return new()

    def make_old(before):
        def old():
            forget()  # the planner before built the set's occluders on every call
            geo = cfg.geometry
            return before.plan(cfg.scene, cfg.brief, geo, geo.fidelity)
        return old

    return new, make_old, cold


def interleaved(new: Callable, old: Callable, repeat: int) -> tuple[list, list, object, object]:
    """(wall, CPU) times [s] of ``repeat`` runs each, in the order old, new, new, old, ...;
    the last results. CPU is the process's (every thread's) time."""
    t_new, t_old, r_new, r_old = [], [], None, None
    for i in range(repeat):
        order = (("old", old), ("new", new)) if i % 2 == 0 else (("new", new), ("old", old))
        for which, fn in order:
            t0, c0 = time.perf_counter(), time.process_time()
            res = fn()
            dt = (time.perf_counter() - t0, time.process_time() - c0)
            if which == "new":
                t_new.append(dt)
                r_new = res
            else:
                t_old.append(dt)
                r_old = res
    return t_new, t_old, r_new, r_old


def rig_case(before, n_l: int, n_t: int, repeat: int) -> dict:
    scene, brief = rig(n_l, n_t)
    t_new, t_old, r_new, r_old = interleaved(lambda: plan(scene, brief),
                                             lambda: before.plan(scene, brief), repeat)
    pb = Problem(scene, brief)
    t_eval, t_kernel, pairs = light_cost(scene, brief)
    return {"case": f"{n_l} lamps x {n_t} targets", "new": t_new, "old": t_old,
            "r_new": r_new, "r_old": r_old, "s_new": search_objective(pb, r_new.settings),
            "s_old": search_objective(pb, r_old.settings), "eval": t_eval,
            "kernel": t_kernel, "pairs": pairs}


def replan_case(before, n_l: int, n_t: int, repeat: int) -> dict:
    """A console's re-plan: the rig stands at the new planner's plan and is planned again,
    by the planner before (its one, cold, search) and by the new one with ``warm=True``."""
    scene, brief = rig(n_l, n_t)
    settled = scene.with_settings(plan(scene, brief).settings)
    t_new, t_old, r_new, r_old = interleaved(lambda: plan(settled, brief, warm=True),
                                             lambda: before.plan(settled, brief), repeat)
    pb = Problem(settled, brief)
    return {"case": f"{n_l} x {n_t} re-plan (warm)", "new": t_new, "old": t_old,
            "r_new": r_new, "r_old": r_old, "s_new": search_objective(pb, r_new.settings),
            "s_old": search_objective(pb, r_old.settings)}


def print_table(rows: list[dict], repeat: int) -> None:
    print(f"\nmedian of {repeat} interleaved runs each (shared 2-core machine)")
    print(f"{'case':<26} {'wall s: before':>14} {'new':>7} {'ratio':>6}  "
          f"{'CPU s: before':>13} {'new':>7} {'ratio':>6}  {'fun: before':>11} {'new':>9}  "
          f"{'search: before':>14} {'new':>9}  {'nit/nfev: before':>16} {'new':>8}")
    for r in rows:
        (wo, co), (wn, cn) = (tuple(statistics.median(t[i] for t in r[k]) for i in (0, 1))
                              for k in ("old", "new"))
        ro, rn = r["r_old"], r["r_new"]
        s_old = f"{r['s_old']:.6g}" if "s_old" in r else "-"
        s_new = f"{r['s_new']:.6g}" if "s_new" in r else "-"
        print(f"{r['case']:<26} {wo:>14.3f} {wn:>7.3f} {wo / wn:>5.1f}x  {co:>13.3f} "
              f"{cn:>7.3f} {co / cn:>5.1f}x  {ro.fun:>11.5g} {rn.fun:>9.5g}  {s_old:>14} "
              f"{s_new:>9}  {f'{ro.nit}/{ro.nfev}':>16} {f'{rn.nit}/{rn.nfev}':>8}")
    print("\none light evaluation of the search (A(θ) and ∂A/∂θ) against the Warn kernel for the "
          "same pairs (best of 20)")
    print(f"{'case':<26} {'pairs':>7} {'eval ms':>8} {'kernel ms':>10} {'eval/kernel':>11} "
          f"{'plan ms/nfev':>12}")
    for r in rows:
        if "eval" not in r:
            continue
        per = 1e3 * statistics.median(t[0] for t in r["new"]) / max(r["r_new"].nfev, 1)
        print(f"{r['case']:<26} {r['pairs']:>7} {1e3 * r['eval']:>8.3f} "
              f"{1e3 * r['kernel']:>10.3f} {r['eval'] / r['kernel']:>10.2f}x {per:>12.2f}")


#: the stages the profile times: (label, attribute path in a planner package)
STAGES = (("problem set-up", "search.Problem.__init__"),
          ("search (L-BFGS-B + evaluations)", "search.Problem.search"),
          ("  evaluations F(θ), ∇F(θ)", "search.Problem.objective"),
          ("    light A(θ), ∂A/∂θ", "search.Problem.matrix"),
          ("    output solve", "search.Problem.solve_outputs"),
          ("  idle knobs put back", "search.Problem._rest_idle"),
          ("final prediction", "search.predict"),
          ("verdicts", "search._verdicts"))


def profile(pkg, scene: Scene, brief: Brief) -> dict[str, tuple[float, float, int]]:
    """Wall [s], CPU [s] and calls of each stage of one plan by the planner package ``pkg``
    (its functions wrapped in place for the run, then restored); "L-BFGS-B steps" is scipy's
    setulb, "total" the whole call."""
    import scipy.optimize._lbfgsb_py as lbfgsb

    acc: dict[str, list] = {}
    undo = []

    def wrap(owner, name: str, label: str) -> None:
        fn = getattr(owner, name)
        acc[label] = [0.0, 0.0, 0]

        def timed(*a, **k):
            t, c = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **k)
            finally:
                e = acc[label]
                e[0] += time.perf_counter() - t
                e[1] += time.process_time() - c
                e[2] += 1

        setattr(owner, name, timed)
        undo.append((owner, name, fn))

    search = importlib.import_module(f"{pkg.__name__}.search")
    for label, path in STAGES:
        parts = path.split(".")[1:]
        owner = search
        for part in parts[:-1]:
            owner = getattr(owner, part)
        wrap(owner, parts[-1], label)
    wrap(lbfgsb._lbfgsb, "setulb", "  L-BFGS-B steps (setulb)")
    try:
        t, c = time.perf_counter(), time.process_time()
        pkg.plan(scene, brief)
        acc["total"] = [time.perf_counter() - t, time.process_time() - c, 1]
    finally:
        for owner, name, fn in reversed(undo):
            setattr(owner, name, fn)
    return {k: tuple(v) for k, v in acc.items()}


def print_profile(before, n_l: int, n_t: int) -> None:
    import twin.plan as new_pkg

    scene, brief = rig(n_l, n_t)
    old, new = profile(before, scene, brief), profile(new_pkg, scene, brief)
    print(f"\nwhere the time goes: {n_l} lamps x {n_t} targets, one plan each "
          f"(wall and CPU seconds; calls)")
    print(f"{'stage':<34} {'before wall':>11} {'CPU':>7} {'calls':>6}   "
          f"{'new wall':>8} {'CPU':>7} {'calls':>6}")
    for label in [lb for lb, _ in STAGES[:2]] + ["  L-BFGS-B steps (setulb)"] + \
            [lb for lb, _ in STAGES[2:]] + ["total"]:
        o, n = old[label], new[label]
        print(f"{label:<34} {o[0]:>11.3f} {o[1]:>7.3f} {o[2]:>6}   "
              f"{n[0]:>8.3f} {n[1]:>7.3f} {n[2]:>6}")


def run_naive(scene: Scene, brief: Brief, seconds: float, target: float,
              ) -> tuple[float, float, float | None, str]:
    """minimize over (outputs, geometry) with 2-point numeric gradients, from the planner's
    first start: total time, best objective, time it first reached ``target`` (None if
    never), scipy's message."""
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
        A = contribution_matrix(pb.lamps_at(x[n_o:], pb.brief.plan_soft), pb.probes)
        M, d = pb.rows.system(A, pb.probes.ambient)
        ph = pb.mult * hinge(M @ o - d, pb.rows.kind)
        val = float(ph @ ph)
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
        msg = str(res.message)
    except Out:
        msg = f"stopped at the time cap {seconds:.0f} s"
    return time.perf_counter() - t0, best["f"], best["hit"], msg


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 x 500 and studio-set only")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved runs per planner")
    ap.add_argument("--before", default=BEFORE, help="git commit of the planner to compare")
    ap.add_argument("--naive", action="store_true", help="also the all-parameter baseline")
    ap.add_argument("--profile", action="store_true",
                    help="only the table of where the time goes, before and new")
    ap.add_argument("--naive-factor", type=float, default=12.0,
                    help="stop the naive baseline after this many times the planner's time")
    args = ap.parse_args()
    before = load_before(args.before)
    print(f"before: twin.plan of commit {args.before}; new: this tree")
    if args.profile:
        for n_l, n_t in ([(12, 500)] if args.quick else [(24, 2000), (12, 500)]):
            print_profile(before, n_l, n_t)
        return
    sizes = [(12, 500)] if args.quick else [(24, 2000), (12, 500)]
    rows = [rig_case(before, n_l, n_t, args.repeat) for n_l, n_t in sizes]
    rows.append(replan_case(before, *sizes[0], args.repeat))
    new, make_old, cold = studio_case()
    new()  # the console has loaded the set once
    t_new, t_old, r_new, r_old = interleaved(new, make_old(before), 5 * args.repeat)
    rows.append({"case": "studio-set (warm set)", "new": t_new, "old": t_old,
                 "r_new": r_new, "r_old": r_old})
    t_cold, t_old2, r_cold, r_old2 = interleaved(cold, make_old(before), 5 * args.repeat)
    rows.append({"case": "studio-set (cold set)", "new": t_cold, "old": t_old2,
                 "r_new": r_cold, "r_old": r_old2})
    print_table(rows, args.repeat)
    if args.naive:
        n_l, n_t = sizes[0]
        scene, brief = rig(n_l, n_t)
        t_p = statistics.median(t[0] for t in rows[0]["new"])
        t_b, f_b, hit, msg = run_naive(scene, brief, args.naive_factor * t_p, rows[0]["s_new"])
        reach = (f"reached the plan's search objective after {hit:.1f} s ({hit / t_p:.1f}x)"
                 if hit is not None else f"never reached the plan's search objective within "
                 f"{t_b:.0f} s (> {t_b / t_p:.1f}x)")
        print(f"\nnaive all-parameter L-BFGS-B on {n_l} x {n_t}: best {f_b:.6g}; {reach}; {msg}")


if __name__ == "__main__":
    main()
