"""The planner: geometry searched over the exact output solve (variable projection).

:func:`plan` takes a scene and a brief and returns a :class:`twin.plan.result.PlanResult`.

Notes
-----
Let θ be the geometric knobs (cone half-angles, door and flap limits) and o the outputs.
The residuals r(θ, o) = M(θ) o − d are linear in o, so the outer problem is
F(θ) = min_o f(θ, o) with the inner minimum found exactly (:mod:`twin.plan.solve`). By the
envelope theorem, ∇F(θ) = ∂f/∂θ at the inner minimiser: each knob belongs to one lamp, so
∂M/∂θ_k is one column, the lamp's unshaped light times the derivative of its shaping factor
(:mod:`twin.plan.shape`); the unshaped light is computed once. Hard-edged doors and cones are
searched with edges softened to ``brief.plan_soft`` so that F has a gradient; the chosen
geometry is then snapped to the motor steps, the outputs are solved again exactly with the
real edges, snapped to the dimmer steps, and the scene is predicted at exactly those settings.
The outer problem is solved by L-BFGS-B within the device ranges from a few deterministic
starts (current, fully open, mid-range) with the widest edges; the best two are followed
through the narrower edges (continuation), each is finished on the real rig (snapped, hard
edges), and the one that meets the brief best there is kept (first on ties).

At the ``shadows`` and ``soft`` fidelity levels the probes' visibility of every lamp is
computed once (:func:`twin.plan.matrix.with_visibility`; it does not depend on the knobs or
the levels) and multiplies every column, its knob derivatives included; the final prediction
is :func:`twin.fidelity.predict_at_fidelity` at the same level. ``bounce`` is planned at
``soft`` (indirect light depends on where doors and cones send the light) and says so.

Golub & Pereyra, "Separable nonlinear least squares: the variable projection method and its
applications", Inverse Problems 19 (2003) R1-R26.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from twin import yoke as yk
from twin.blas import one_blas_thread
from twin.fidelity import LEVELS, SetGeometry, predict_at_fidelity
from twin.geometry import Mesh, empty
from twin.plan.aim import aim_start, aimed_column, iso_view
from twin.plan.brief import DOOR_FIELDS, FLAP_FIELDS, Brief
from twin.plan.matrix import (
    Probes,
    contribution_matrix,
    with_visibility,
)
from twin.plan.result import STATUS_MESSAGES, PlanResult, explain, outcome
from twin.plan.rows import Rows, build_rows, make_probes
from twin.plan.shape import ShapeStack, lamp_views
from twin.plan.solve import (
    HARD_TOL,
    HARD_WEIGHT,
    exact_solve,
    hinge,
    least_total,
    penalty_solve,
)
from twin.prediction import predict
from twin.scene import Doors, Flaps, Lamp, LampSetting, Scene

#: missed wishes spelled out in the message (all are in ``PlanResult.missed``)
MESSAGE_MISSES = 5
#: the geometric search runs with edges these many times ``plan_soft`` wide, in turn
CONTINUATION = (10.0, 4.0, 2.0, 1.0)
#: the best starts (after the widest edges) refined through the narrower edges
REFINED = 2


@dataclass(frozen=True)
class Knob:
    """One geometric parameter: lamp index, field ("cone", "doors", "flaps"), index in that
    field's limits, range [rad or m], device step (0 = continuous), the value now."""

    lamp: int
    field: str
    index: int
    lo: float
    hi: float
    step: float
    now: float
    yoke: object = None  # pan/tilt knobs: the lamp's twin.yoke.Yoke

    @property
    def open_end(self) -> float:
        """The value that lets most light through (cone wide, doors/flaps out)."""
        return self.hi if self.field == "cone" or self.index % 2 == 1 else self.lo


def knobs_of(scene: Scene, brief: Brief) -> list[Knob]:
    out: list[Knob] = []
    for li, lp in enumerate(scene.lamps):
        fr = brief.freedom(lp.name)
        if fr is None:
            continue
        if fr.aim is not None:
            y = fr.aim
            pt = yk.angles(y, lp.aim) or (y.pan_home, y.tilt_home)
            out.append(Knob(li, "pan", 0, *y.pan_range, fr.pan_step, pt[0], y))
            out.append(Knob(li, "tilt", 0, *y.tilt_range, fr.tilt_step, pt[1], y))
        if fr.cone is not None:
            now = lp.cone if lp.cone is not None else fr.cone[1]
            out.append(Knob(li, "cone", 0, *fr.cone, fr.cone_step, now))
        for fld, ranges, base, step in (
                ("doors", fr.doors, (lp.doors or Doors()).limits(), fr.door_step),
                ("flaps", fr.flaps, (lp.flaps or Flaps()).limits(), fr.flap_step)):
            for i, rng in enumerate(ranges or ()):
                if rng is not None:
                    out.append(Knob(li, fld, i, rng[0], rng[1], step, base[i]))
    return out


def with_knobs(lamp: Lamp, knobs: list[Knob], values: np.ndarray, soften: float = 0.0) -> Lamp:
    """``lamp`` with its knobs set to ``values``; hard edges softened to ``soften`` [rad]."""
    ch: dict[str, object] = {}
    doors = list((lamp.doors or Doors()).limits())
    flaps = list((lamp.flaps or Flaps()).limits())
    moved = set()
    pan_tilt: dict[str, float] = {}
    for k, v in zip(knobs, values, strict=True):
        moved.add(k.field)
        if k.field in ("pan", "tilt"):
            pan_tilt[k.field] = float(v)
            y = k.yoke
        elif k.field == "cone":
            ch["cone"] = float(v)
        elif k.field == "doors":
            doors[k.index] = float(v)
        else:
            flaps[k.index] = float(v)
    if "cone" in moved:
        ch["cone_soft"] = min(max(lamp.cone_soft, soften), float(ch["cone"]))
    if "doors" in moved:
        soft = (lamp.doors.soft if lamp.doors else 0.0)
        ch["doors"] = Doors(*doors, soft=max(soft, soften))
    if "flaps" in moved:
        ch["flaps"] = Flaps(*flaps, soft_m=lamp.flaps.soft_m if lamp.flaps else 0.0)
    if pan_tilt:
        ch["aim"] = tuple(float(a) for a in yk.aim(y, pan_tilt["pan"], pan_tilt["tilt"]))
    return replace(lamp, **ch) if ch else lamp


class Problem:
    """The brief compiled for one scene: probes, rows, bounds, knobs, and F(θ) with ∇F."""

    def __init__(self, scene: Scene, brief: Brief, mesh: Mesh | None = None,
                 level: str = "direct", samples: int = 64, seed: int = 0) -> None:
        self.scene, self.brief = scene, brief
        self.probes: Probes = with_visibility(make_probes(scene, brief), scene,
                                              mesh if mesh is not None else empty(), level,
                                              samples, seed)
        lamps = scene.lamps
        self.o0 = np.array([lp.output for lp in lamps], float)
        lo, hi = self.o0.copy(), self.o0.copy()
        watts = np.ones(len(lamps))
        for i, lp in enumerate(lamps):
            fr = brief.freedom(lp.name)
            if fr is not None and fr.level is not None:
                lo[i], hi[i] = (float(lp.dimmer.output(v)) for v in fr.level)
            if fr is not None:
                watts[i] = fr.watts
        self.free = hi > lo
        self.lb, self.ub = lo[self.free], hi[self.free]
        self.rows: Rows = build_rows(scene, brief, self.probes, self.o0, self.free, watts)
        self.knobs = knobs_of(scene, brief)
        self.by_lamp: dict[int, list[int]] = {}
        for k, kn in enumerate(self.knobs):
            self.by_lamp.setdefault(kn.lamp, []).append(k)
        self.theta0 = np.array([min(max(k.now, k.lo), k.hi) for k in self.knobs])
        self.aiming = {i: iso_view(lamps[i], self.probes) for i, ks in self.by_lamp.items()
                       if any(self.knobs[k].field == "pan" for k in ks)}
        self.moving = [i for i in self.by_lamp if i not in self.aiming]
        views = lamp_views([lamps[i] for i in self.moving],
                           [{self.knobs[k].field for k in self.by_lamp[i]} for i in self.moving],
                           self.probes)
        #: knob indices in the stack's order (lamp by lamp)
        self.order = np.array([k for i in self.by_lamp if i not in self.aiming
                               for k in self.by_lamp[i]], int)
        self.in_order = bool(np.array_equal(self.order, np.arange(len(self.knobs))))
        self.knob_lamp = np.array([k.lamp for k in self.knobs], int)
        self.stack = (ShapeStack([(lamps[i], [self.knobs[k] for k in self.by_lamp[i]], v)
                                  for i, v in zip(self.moving, views, strict=True)])
                      if self.moving else None)
        fixed = [i for i in range(len(lamps)) if i not in self.by_lamp]
        self.in_order = self.in_order and not self.aiming
        cols = contribution_matrix([lamps[i] for i in fixed], self.probes)
        self.fixed_cols = {i: cols[:, j] for j, i in enumerate(fixed)}
        self.mult = np.where(self.rows.hard, HARD_WEIGHT, 1.0)
        self.nfev = 0
        self.soften = brief.plan_soft
        self._x = np.clip(self.o0[self.free], self.lb, self.ub)

    # -- the light -----------------------------------------------------------------------
    def lamps_at(self, theta: np.ndarray, soften: float) -> list[Lamp]:
        out = list(self.scene.lamps)
        for li, ks in self.by_lamp.items():
            out[li] = with_knobs(out[li], [self.knobs[k] for k in ks], theta[ks], soften)
        return out

    def matrix(self, theta: np.ndarray, soften: float, grad: bool = False,
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """A (P, L) at θ and, with ``grad``, ∂A[:, lamp of k]/∂θ_k (P, K) per knob (exact,
        from the shaping factors of :mod:`twin.plan.shape`)."""
        self.nfev += 1
        A = np.empty((self.probes.n, len(self.scene.lamps)))
        for i, c in self.fixed_cols.items():
            A[:, i] = c
        if not self.aiming:  # no moving light: as before
            if self.stack is None:
                return A, None
            in_order = self.in_order
            cols, dA = self.stack.columns(theta if in_order else theta[self.order], soften,
                                          grad)
            A[:, self.moving] = cols
            if dA is not None and not in_order:
                dA = dA[:, np.argsort(self.order)]
            return A, dA
        dA = np.zeros((self.probes.n, len(self.knobs))) if grad else None
        if self.stack is not None:
            cols, dS = self.stack.columns(theta[self.order], soften, grad)
            A[:, self.moving] = cols
            if dS is not None:
                dA[:, self.order] = dS
        self._aimed_columns(theta, soften, A, dA)
        return A, dA

    def _aimed_columns(self, theta: np.ndarray, soften: float, A: np.ndarray,
                       dA: np.ndarray | None) -> None:
        """The columns of the moving lights (pan, tilt, cone knobs: twin.plan.aim) into A,
        their knob derivatives into dA (when given)."""
        for i, (base, u) in self.aiming.items():
            ks = {self.knobs[k].field: k for k in self.by_lamp[i]}
            lamp = self.scene.lamps[i]
            cone = float(theta[ks["cone"]]) if "cone" in ks else lamp.cone
            soft = max(lamp.cone_soft, soften) if "cone" in ks else lamp.cone_soft
            A[:, i], d = aimed_column(lamp, base, u, self.knobs[ks["pan"]].yoke,
                                      float(theta[ks["pan"]]), float(theta[ks["tilt"]]),
                                      cone, soft, dA is not None)
            if dA is not None:
                for f, k in ks.items():
                    dA[:, k] = d[f]

    def solve_outputs(self, A: np.ndarray, exact: bool,
                      system: tuple[np.ndarray, np.ndarray] | None = None,
                      ) -> tuple[np.ndarray, bool]:
        """Outputs (L,) for the matrix A; exact (hard rows as constraints) or penalised;
        ``system`` (M, d) of A if already formed."""
        M, d = system if system is not None else self.rows.system(A, self.probes.ambient)
        fr = self.free
        d_f = d - M[:, ~fr] @ self.o0[~fr]
        Mf = M[:, fr]
        if exact:
            x, ok = exact_solve(Mf, d_f, self.rows, self._x, self.lb, self.ub)
            x = least_total(Mf, d_f, self.rows, x, self.lb, self.ub)
        else:
            x, _ = penalty_solve(Mf, d_f, self.rows.kind, self.mult, self._x, self.lb, self.ub)
            ok = True
        self._x = x
        o = self.o0.copy()
        o[fr] = x
        return o, ok

    def objective(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """F(θ) (penalised inner minimum + motion cost) and ∇F(θ)."""
        A, dA = self.matrix(theta, self.soften, grad=True)
        M, d = self.rows.system(A, self.probes.ambient)
        o, _ = self.solve_outputs(A, exact=False, system=(M, d))
        ph = self.mult * hinge(M @ o - d, self.rows.kind)
        f = float(ph @ ph)
        u = self.rows.CT @ (2.0 * self.mult * ph)  # ∂f/∂E at the probes
        g = (u @ dA) * o[self.knob_lamp] if self.knobs else np.zeros(0)
        mu = self.brief.least_motion
        if mu > 0:
            dt = theta - self.theta0
            f += mu * float(dt @ dt)
            g = g + 2.0 * mu * dt
        return f, g

    def starts(self) -> list[np.ndarray]:
        lo = np.array([k.lo for k in self.knobs])
        hi = np.array([k.hi for k in self.knobs])
        cands = [self.theta0, np.array([k.open_end for k in self.knobs]), 0.5 * (lo + hi)]
        if self.aiming:  # moving lights aimed at their probes, cones open
            cands.insert(1, self._aimed_start())
        for frac in (0.25, 0.75, 0.125, 0.875):
            cands.append(lo + frac * (hi - lo))
        out: list[np.ndarray] = []
        for c in cands:
            if not any(np.allclose(c, o) for o in out):
                out.append(c)
        return out[: max(1, self.brief.starts)]

    def _aimed_start(self) -> np.ndarray:
        """Every knob at its open end, each moving light aimed at the probes' centroid."""
        th = np.array([k.open_end for k in self.knobs])
        for i in self.aiming:
            ks = {self.knobs[k].field: k for k in self.by_lamp[i]}
            pt = aim_start(self.scene.lamps[i], self.knobs[ks["pan"]].yoke, self.probes.points)
            if pt is not None:
                th[ks["pan"]], th[ks["tilt"]] = pt
        return th

    def search(self, warm: bool = False) -> tuple[list[np.ndarray], int]:
        """The refined θ candidates, best search objective first, and the total number of
        outer iterations; ``warm``: one tightly converged run from the current geometry at
        the final edge width only.

        Every start is first run with the widest edges (loosely converged); the best
        :data:`REFINED` of them are then refined through the narrower edges to ``plan_soft``
        (the last stage tightly converged). Which of them is best is decided on the real rig
        (hard edges, motor and dimmer steps) by :func:`plan`: the softened objective that
        guides the search ranks near-equal basins by a margin smaller than snapping moves
        them. Ties go to the earlier start, so the answer is reproducible."""
        if not self.knobs:
            return [self.theta0], 0
        final = self.brief.plan_soft
        if warm:  # the rig's geometry is a plan already: refine it where it is
            x, _, n = self._minimize(self.theta0, final, loose=False)
            return [self._rest_idle(x)], n
        softs = [c * final for c in CONTINUATION]
        found, nit = [], 0
        for i, th in enumerate(self.starts()):
            self._x = np.clip(self.o0[self.free], self.lb, self.ub)
            x, f, n = self._minimize(th, softs[0], loose=len(softs) > 1)
            nit += n
            found.append((f, i, x))
        refined = []
        for f, i, x in sorted(found, key=lambda c: (c[0], c[1]))[:REFINED]:
            for k, soft in enumerate(softs[1:], start=2):
                x, f, n = self._minimize(x, soft, loose=k < len(softs))
                nit += n
            refined.append((f, i, x))
        refined.sort(key=lambda c: (c[0], c[1]))
        return [self._rest_idle(x) for _, _, x in refined], nit

    def _rest_idle(self, theta: np.ndarray) -> np.ndarray:
        """Knobs whose edge touches no probe go back to where they are now (least motion):
        all at once if that costs nothing, else one by one."""
        self.soften = self.brief.plan_soft
        f0, _ = self.objective(theta)
        _, dA = self.matrix(theta, self.soften, grad=True)
        idle = [k for k in range(len(self.knobs))
                if not np.any(dA[:, k]) and theta[k] != self.theta0[k]]
        if not idle:
            return theta
        slack = 1e-9 * max(f0, 1e-12)

        def cheap(cand: np.ndarray) -> bool:
            return self.objective(cand)[0] <= f0 + slack

        cand = theta.copy()
        cand[idle] = self.theta0[idle]
        if cheap(cand):
            return cand
        out = theta.copy()
        for k in idle:
            trial = out.copy()
            trial[k] = self.theta0[k]
            if cheap(trial):
                out = trial
        return out

    def _minimize(self, th: np.ndarray, soft: float, loose: bool,
                  ) -> tuple[np.ndarray, float, int]:
        self.soften = soft
        res = minimize(self.objective, th, jac=True, method="L-BFGS-B",
                       bounds=[(k.lo, k.hi) for k in self.knobs],
                       options={"maxiter": self.brief.max_iter // (3 if loose else 1),
                                "ftol": 1e-7 if loose else 1e-10, "gtol": 1e-8})
        return np.array(res.x), float(res.fun), int(res.nit)


def snap(values: np.ndarray, step: np.ndarray, lo: np.ndarray, hi: np.ndarray,
         mode: str = "nearest") -> np.ndarray:
    """Nearest (or next lower: "down", next higher: "up") multiple of ``step`` inside
    [lo, hi] (step 0: unchanged, clipped)."""
    v = np.clip(values, lo, hi)
    s = np.where(step > 0, step, 1.0)
    u = v / s
    q = {"nearest": np.round(u), "down": np.floor(u + 1e-9), "up": np.ceil(u - 1e-9)}[mode] * s
    q = np.where(q > hi + 1e-12, q - s, q)
    q = np.where(q < lo - 1e-12, q + s, q)
    return np.where(step > 0, np.clip(q, lo, hi), v)


def _order_limits(lamp: Lamp) -> Lamp:
    """Doors/flaps with a min above its max close to their midpoint (no light, valid)."""
    ch = {}
    for fld in ("doors", "flaps"):
        obj = getattr(lamp, fld)
        if obj is None:
            continue
        names = DOOR_FIELDS if fld == "doors" else FLAP_FIELDS
        vals = dict(zip(names, obj.limits(), strict=True))
        for ax in "xyz"[: len(names) // 2]:
            a, b = vals[f"{ax}_min"], vals[f"{ax}_max"]
            if a > b:
                vals[f"{ax}_min"] = vals[f"{ax}_max"] = 0.5 * (a + b)
        ch[fld] = replace(obj, **vals)
    return replace(lamp, **ch)


def plan(scene: Scene, brief: Brief, geometry: SetGeometry | Mesh | None = None,
         fidelity: str = "direct", *, samples: int | None = None, seed: int = 0,
         warm: bool = False) -> PlanResult:
    """Settings for ``scene`` that meet ``brief`` as well as the rig allows (see module).

    ``geometry`` the set (a :class:`twin.fidelity.SetGeometry` or a mesh) for the
    ``fidelity`` level "direct" | "shadows" | "soft" | "bounce" (planned at "soft");
    ``samples`` disc samples per probe–lamp pair at "soft" (default: the geometry's, else
    64); ``seed`` fixes the disc samples, so the same brief gives the same settings.
    ``warm``: the scene's cones, doors and flaps are already a plan (the previous one, or the
    rig as it stands after it): the search refines them from there, with no other starts and
    no wider edges (a re-plan after a small change, in a fraction of the time; a local
    answer, where the cold search looks further afield)."""
    t0 = time.perf_counter()
    if fidelity not in LEVELS:
        raise ValueError(f"unknown fidelity level '{fidelity}' ({', '.join(LEVELS)})")
    geo = geometry if isinstance(geometry, SetGeometry) else SetGeometry(
        mesh=geometry if geometry is not None else empty())
    n_samples = int(samples if samples is not None else geo.samples)
    level = "soft" if fidelity == "bounce" else fidelity
    with one_blas_thread():
        pb = Problem(scene, brief, geo.mesh, level, n_samples, seed)
        thetas, nit = pb.search(warm)
        lamps, A, o, settings, o_snap = best_final(pb, thetas)
        final = scene.with_settings(settings)
        pred = (predict(final) if level == "direct" else
                predict_at_fidelity(final, geo, level, samples=n_samples, seed=seed))
        res = judge(pb, lamps, A, o, o_snap, settings, pred)
    note = ("planned and predicted at the soft level, not bounce: indirect light depends on "
            "where doors and cones send the light, so it is not planned (see it with "
            "`rig predict --fidelity bounce --settings`)" if fidelity == "bounce" else "")
    return replace(res, message=res.message + (f"; {note}" if note else ""), nit=nit,
                   nfev=pb.nfev, time=time.perf_counter() - t0, fidelity=level)


def best_final(pb: Problem, thetas: list[np.ndarray]) -> tuple:
    """Of the searched candidates, the one whose real rig (:func:`final_geometry`, then
    :func:`final_outputs`) meets the brief best: the least hard-limit breach (below
    HARD_TOL all count as met), then the least soft residual, then the earlier candidate.
    Returns its lamps, matrix A, exact outputs, settings and snapped outputs."""
    best, best_key = None, None
    for k, theta in enumerate(thetas):
        lamps, A = final_geometry(pb, theta)
        o, settings, o_snap = final_outputs(pb, lamps, A)
        hard, soft = snapped_cost(pb, A, o_snap)
        key = (max(hard, HARD_TOL), soft, k)
        if best_key is None or key < best_key:
            best, best_key = (lamps, A, o, settings, o_snap), key
    return best


def snapped_cost(pb: Problem, A: np.ndarray, o: np.ndarray) -> tuple[float, float]:
    """The largest hard-row breach and the soft residual (the plan's ``fun``) of outputs
    ``o`` on matrix ``A``."""
    M, d = pb.rows.system(A, pb.probes.ambient)
    r = hinge(M @ o - d, pb.rows.kind)
    hard = pb.rows.hard
    return float(np.max(np.abs(r[hard]), initial=0.0)), float(r[~hard] @ r[~hard])


def final_geometry(pb: Problem, theta: np.ndarray) -> tuple[list[Lamp], np.ndarray]:
    """The searched knobs ``theta`` snapped to the motor steps: the lamps with those real
    (hard-edged) limits, and their matrix A (P, L)."""
    steps = np.array([k.step for k in pb.knobs])
    theta = snap(theta, steps, np.array([k.lo for k in pb.knobs]),
                 np.array([k.hi for k in pb.knobs]))
    lamps = [_order_limits(lp) for lp in pb.lamps_at(theta, 0.0)]
    pb.nfev += 1
    return lamps, contribution_matrix(lamps, pb.probes)


def final_outputs(pb: Problem, lamps: list[Lamp], A: np.ndarray,
                  ) -> tuple[np.ndarray, dict[str, LampSetting], np.ndarray]:
    """The exact outputs (L,) for the final geometry, and the settings with levels snapped
    to the dimmer steps (nearest, unless rounding down or up keeps a limit that the nearest
    breaks) with the outputs (L,) they give."""
    pb._x = np.clip(pb.o0[pb.free], pb.lb, pb.ub)
    o, _ = pb.solve_outputs(A, exact=True)
    if not pb.brief.wishes:  # nothing asked: the rig stays as it is (not dimmed to save energy)
        o = pb.o0.copy()
    snaps = [_settings(pb.scene, pb.brief, lamps, o, mode) for mode in ("nearest", "down", "up")]
    costs = [snapped_cost(pb, A, os_) for _, os_ in snaps]
    pick = min(range(3), key=lambda k: (max(costs[k][0], HARD_TOL), costs[k][1], k))
    settings, o_snap = snaps[pick]
    return o, settings, o_snap


def judge(pb: Problem, lamps: list[Lamp], A: np.ndarray, o: np.ndarray, o_snap: np.ndarray,
          settings: dict[str, LampSetting], pred) -> PlanResult:
    """The plan's verdicts: each wish judged at the predicted values, what is missed and
    what binds, the status and its message (nit, nfev, time left for the caller)."""
    scene, brief = pb.scene, pb.brief
    E = A @ o_snap + pb.probes.ambient
    value = dict(zip(pb.probes.keys, E, strict=True))
    # a target's own illuminance is reported as the prediction has it (at "soft" the
    # prediction samples its discs afresh; cylindrical values exist only in the planner)
    row = {t.name: i for i, t in enumerate(scene.targets)}
    for key in value:
        if key[1] == "normal":
            value[key] = float(pred.lux[row[key[0]]])
    outs = tuple(outcome(w, value, brief.tolerance) for w in brief.wishes)
    M, d = pb.rows.system(A, pb.probes.ambient)
    resid = hinge(M @ o_snap - d, pb.rows.kind)
    soft = ~pb.rows.hard
    missed, binding = _verdicts(pb, outs, A, o, lamps)  # limits judged before snapping
    hard_missed = any(not x.met and getattr(x.wish, "hard", False) for x in outs)
    if not brief.wishes:
        status = 3
    elif all(x.met for x in outs):
        status = 0
    else:
        status = 2 if hard_missed else 1
    shown = missed[:MESSAGE_MISSES]
    more = f"; and {len(missed) - len(shown)} more missed" if len(missed) > len(shown) else ""
    msg = STATUS_MESSAGES[status] + ("; " + "; ".join(shown) if shown else "") + more
    return PlanResult(settings=settings, prediction=pred, outputs=o_snap, wishes=outs,
                      residuals=resid, fun=float(resid[soft] @ resid[soft]),
                      success=status in (0, 3), status=status, message=msg,
                      missed=tuple(missed), binding=tuple(binding), nit=0, nfev=0, time=0.0)


def _settings(scene: Scene, brief: Brief, lamps: list[Lamp], o: np.ndarray,
              mode: str = "nearest") -> tuple[dict[str, LampSetting], np.ndarray]:
    """Levels from outputs through each dimmer curve, snapped to the level step; geometry of
    the lamps the brief may move. Returns the settings and the outputs they give."""
    settings: dict[str, LampSetting] = {}
    o_snap = o.copy()
    for i, (lp0, lp) in enumerate(zip(scene.lamps, lamps, strict=True)):
        fr = brief.freedom(lp.name)
        level = lp0.level
        if fr is not None and fr.level is not None:
            raw = float(lp.dimmer.level_for(o[i]))
            lo, hi = fr.level
            level = float(snap(np.array([raw]), np.array([fr.level_step]), np.array([lo]),
                               np.array([hi]), mode)[0])
            o_snap[i] = float(lp.dimmer.output(level))
        moves = fr is not None and fr.cone is not None
        aims = fr is not None and fr.aim is not None
        geo_d = fr is not None and fr.doors is not None and any(r is not None for r in fr.doors)
        geo_f = fr is not None and fr.flaps is not None and any(r is not None for r in fr.flaps)
        settings[lp.name] = LampSetting(level=level, cone=lp.cone if moves else None,
                                        doors=lp.doors if geo_d else None,
                                        flaps=lp.flaps if geo_f else None,
                                        aim=lp.aim if aims else None)
    return settings, o_snap


def _verdicts(pb: Problem, outs: tuple, A: np.ndarray, o: np.ndarray, lamps: list[Lamp],
              ) -> tuple[list[str], list[str]]:
    names = [lp.name for lp in lamps]
    fr = pb.free
    lo, hi = pb.o0.copy(), pb.o0.copy()
    lo[fr], hi[fr] = pb.lb, pb.ub
    span = np.maximum(hi - lo, 1e-12)
    at_max: dict[str, str | None] = {}
    at_min: dict[str, str | None] = {}
    for i, lp in enumerate(lamps):
        fx = None
        if not fr[i]:
            fx = f"fixed at {100 * pb.scene.lamps[i].level:.0f}%"
        fr_i = pb.brief.freedom(lp.name)
        brief_level = fr_i.level if fr_i is not None and fr_i.level is not None else (0.0, 1.0)
        top = o[i] >= hi[i] - 1e-6 * span[i]
        bottom = o[i] <= lo[i] + 1e-6 * span[i]
        at_max[lp.name] = fx or (f"at {100 * brief_level[1]:.0f}%" if top else None)
        at_min[lp.name] = fx or (f"at {100 * brief_level[0]:.0f}%" if bottom else None)
    # what each lamp can give on the target of a missed one-target wish (its first probe)
    first: dict[str, int] = {}
    for r, (t, _m) in enumerate(pb.probes.keys):
        first.setdefault(t, r)
    top = np.maximum(hi, 1e-12)
    contrib: dict[str, dict[str, float]] = {}
    for t in {x.targets[0] for x in outs if not x.met and len(x.targets) == 1} & first.keys():
        row = A[first[t]] * top
        contrib[t] = {n: float(row[i]) for i, n in enumerate(names) if row[i] > 1e-3}
    missed, binding = [], []
    for x in outs:
        if x.met:
            continue
        sentence, lims = explain(x, contrib, at_max, at_min, pb.scene.ambient_lux)
        missed.append(sentence)
        binding += [b for b in lims if b not in binding]
    b = pb.brief.budget
    used = float(np.sum(o[fr]))
    if b.max_output is not None and used >= b.max_output * (1 - 1e-6):
        binding.append(f"output budget {b.max_output:g}")
    return missed, binding
