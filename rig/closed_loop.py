"""The closed loop of `rig run --closed-loop`: plan, apply, read the sensors after the fades
settle, update the gains and the ambient (twin/tracking.py), re-plan, apply — until every
wish with a sensor is met within the sensor's uncertainty, an iteration no longer improves,
or the iterations run out.

Each iteration after the first moves every lamp's level by at most ``max_step`` from the
level it had, so the light does not jump visibly. A sensor that does not answer is left out
for the rest of the run; one that reads an impossible value, saturates, or disagrees with the
twin far beyond its uncertainty is left out of that iteration's update; each is reported
once. A lamp whose gain comes out near 0 is dead: the wishes it was needed for are said to be
infeasible, in words, and the loop stops chasing them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rig.apply import reported_settings
from rig.measure import SensorLog, apply_state, read_all, rig_session
from rig.patch import rig_patch
from rig.sensors import SensorBuses, need_sensors, sensor_place
from twin.scene import LampSetting, Target
from twin.tracking import GainState, initial_state, update

#: largest level change per lamp and iteration after the first [1]
MAX_STEP = 0.25
#: readings of every sensor per iteration (their mean is used)
READS = 3
#: a gain below this is a dead lamp
DEAD = 0.05


@dataclass
class Iteration:
    """One pass: ``rows`` per wished target (target, wish, predicted, measured, met),
    the ``gains`` and ``ambient`` after the update, ``left_out`` sensor sentences."""

    number: int
    rows: list[dict[str, Any]]
    settings: dict[str, LampSetting]
    gains: dict[str, float]
    ambient: float
    left_out: list[str] = field(default_factory=list)


@dataclass
class LoopResult:
    """``success`` (every feasible wish with a sensor met), ``message``, ``iterations``,
    ``final`` measured lux per target, ``infeasible`` sentences, sensor ``notes``."""

    success: bool
    message: str
    iterations: list[Iteration]
    final: dict[str, float]
    infeasible: list[str]
    notes: list[str]


def _twin(base: Any, state: GainState) -> Any:
    """The base scene with the tracked gains and ambient."""
    g = state.gains
    lamps = tuple(replace(lp, intensity_cd=lp.intensity_cd * g[lp.name]) for lp in base.lamps)
    return replace(base, lamps=lamps, ambient_lux=state.ambient)


def _plan(cfg: Any, scene: Any, relax: set[str]) -> tuple[dict[str, LampSetting], Any]:
    """Plan ``scene`` (the tracked twin) for the config's brief, with the lux wishes on the
    targets in ``relax`` (infeasible ones) weighted 1000 times less, so that the compromise
    they force does not spoil the feasible wishes."""
    from twin.plan import plan
    from twin.plan.brief import LuxWish

    brief = cfg.brief
    if relax:
        brief = replace(brief, wishes=tuple(
            replace(w, weight=w.weight * 1e-3) if isinstance(w, LuxWish) and w.target in relax
            else w for w in brief.wishes))
    geo = cfg.geometry
    res = plan(scene, brief, geo, geo.fidelity)
    return res.settings, res


def _prior(cfg: Any) -> GainState:
    """The tracker's start: gains 1 and the config's ambient, as uncertain as a rig off its
    datasheet (±35 %); after a calibration (--calibration), as uncertain as that says."""
    names = tuple(lp.name for lp in cfg.scene.lamps)
    cal = cfg.calibrated_by
    if cal is None:
        return initial_state(names, cfg.scene.ambient_lux)
    std = {(p.lamp, p.name): p.std for p in cal.parameters if p.fitted}
    g_std = np.array([max(std.get((n, "gain"), 0.35), 0.03) for n in names])
    a_std = max(std.get((None, "ambient_lux"), 30.0), 2.0)
    st = initial_state(names, cfg.scene.ambient_lux)
    return GainState(st.lamps, st.x, np.diag(np.r_[g_std ** 2, a_std ** 2]))


def _bounded(new: dict[str, LampSetting], old: dict[str, LampSetting], step: float
             ) -> dict[str, LampSetting]:
    out = {}
    for name, st in new.items():
        prev = old.get(name)
        if st.level is not None and prev is not None and prev.level is not None:
            lv = min(max(st.level, prev.level - step), prev.level + step)
            st = replace(st, level=lv)
        out[name] = st
    return out


def closed_loop(cfg: Any, backends: tuple[str, ...], iterations: int = 5,
                max_step: float = MAX_STEP, reads: int = READS) -> LoopResult:
    """Run the closed loop on the rig of ``cfg`` (see the module docstring)."""
    from rig.api import predict_at_level

    sensors = need_sensors(cfg, "--closed-loop")
    patch = rig_patch(cfg)
    places = [(s.name, *sensor_place(s, cfg.scene)) for s in sensors]
    wished = {s.name: t.lux for s in sensors for t in cfg.scene.targets
              if s.target == t.name and t.lux is not None}
    state = _prior(cfg)
    log = SensorLog()
    its: list[Iteration] = []
    infeasible: list[str] = []
    fid = cfg.geometry.fidelity
    level = "soft" if fid == "bounce" else fid
    settings, _ = _plan(cfg, cfg.scene, set())
    applied: dict[str, LampSetting] = {}
    best = math.inf
    with rig_session(patch, sensors, backends, "rig run --closed-loop"), \
            SensorBuses(sensors, backends) as buses:
        for k in range(1, iterations + 1):
            if applied:
                settings = _bounded(settings, applied, max_step)
            res = apply_state(patch, cfg.scene, settings, backends)
            applied = settings
            scene = cfg.scene.with_settings(settings)
            scene = scene.with_settings(reported_settings(res, scene))
            probe = replace(scene, targets=tuple(Target(n, tuple(p), tuple(nm))
                                                 for n, p, nm in places))
            H = predict_at_level(cfg, probe, level).per_lamp  # (S, L) at unit gain
            z, r, ok = _mean_readings(buses, sensors, log, k, reads, patch.retries)
            pred = state.x[-1] + H @ state.x[:-1]
            upd = update(state, H[ok], z[ok], r[ok])
            gated = [s for s, u, zs in zip(np.array(sensors)[ok], upd.used, upd.z_score,
                                           strict=True) if not u]
            left = [f"sensor '{s.name}' reads {z[i]:.4g} lx where the twin predicts "
                    f"{pred[i]:.4g} lx: left out of iteration {k}"
                    for s in gated for i in [sensors.index(s)]]
            state = upd.state
            for line in left:
                if line.split(" reads")[0] not in " ".join(log.notes):
                    log.notes.append(line.replace(f" of iteration {k}", " (disagrees with "
                                                  "the twin far beyond its uncertainty)"))
            rows, worst = _rows(sensors, wished, pred, z, ok, reads, gated, infeasible)
            its.append(Iteration(k, rows, settings, state.gains, state.ambient, left))
            if all(rw["met"] for rw in rows if rw["feasible"] and rw["measured"] is not None):
                return _done(not infeasible, "every feasible wish with a sensor is met within "
                             "its sensor's uncertainty", its, rows, infeasible, log)
            if worst >= best * 0.98 and k > 1:
                return _done(False, "an iteration no longer improves the wishes", its, rows,
                             infeasible, log)
            best = min(best, worst)
            twin = _twin(cfg.scene.with_settings(settings), state)
            settings, planned = _plan(cfg, twin, set())
            infeasible = _infeasible(cfg, state, planned, H, sensors)
            if infeasible:
                relax = {t for t in wished_targets(planned) if f"'{t[0]}' cannot" in
                         " ".join(infeasible)}
                settings, _ = _plan(cfg, twin, {t for t, _ in relax})
    return _done(False, f"stopped after {iterations} iterations", its, its[-1].rows,
                 infeasible, log)


def _mean_readings(buses: SensorBuses, sensors: tuple, log: SensorLog, k: int, reads: int,
                   retries: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of ``reads`` readings per sensor [lx], its standard deviation u·z/√reads [lx],
    and which sensors gave all their readings."""
    got: dict[str, list[float]] = {s.name: [] for s in sensors}
    for _ in range(reads):
        for rd in read_all(buses, sensors, log, f"in iteration {k}", retries):
            if rd.ok:
                got[rd.sensor.name].append(float(rd.lux))
    z = np.array([np.mean(got[s.name]) if len(got[s.name]) == reads else np.nan
                  for s in sensors])
    ok = np.isfinite(z)
    u = np.array([s.uncertainty for s in sensors])
    r = np.where(ok, u * np.maximum(np.nan_to_num(z), 1.0) / math.sqrt(reads), 1.0)
    return np.nan_to_num(z), r, ok


def _rows(sensors: tuple, wished: dict, pred: np.ndarray, z: np.ndarray, ok: np.ndarray,
          reads: int, gated: list, infeasible: list[str]
          ) -> tuple[list[dict[str, Any]], float]:
    """The iteration's table, and the largest relative miss of a feasible wish."""
    rows, worst = [], 0.0
    for i, s in enumerate(sensors):
        if s.name not in wished:
            continue
        w = wished[s.name]
        good = bool(ok[i]) and s not in gated
        m = float(z[i]) if good else None
        tol = 2.0 * s.uncertainty / math.sqrt(reads)
        met = m is not None and abs(m - w) <= tol * max(w, 1.0)
        feasible = not any(t.endswith(f"the wish on '{s.target}' cannot be met")
                           for t in infeasible)
        if m is not None and feasible:
            worst = max(worst, abs(m - w) / max(w, 1.0))
        rows.append({"target": s.target, "sensor": s.name, "wish": w,
                     "predicted": float(pred[i]), "measured": m, "met": met,
                     "feasible": feasible})
    return rows, worst


def wished_targets(res: Any, tol: float = 0.0) -> list[tuple[str, bool]]:
    """(target, met) of every lux wish of a plan; a miss within the relative ``tol`` (the
    sensors' own uncertainty: nothing could tell it from a hit) counts as met."""
    from twin.plan.brief import LuxWish

    return [(o.wish.target, o.met or abs(o.error) <= tol * max(abs(o.wanted), 1.0))
            for o in res.wishes if isinstance(o.wish, LuxWish)]


def _infeasible(cfg: Any, state: GainState, planned: Any, H: np.ndarray, sensors: tuple
                ) -> list[str]:
    """Sentences for the lux wishes the plan on the tracked twin cannot meet: a dead lamp or
    one at full that gives most of the target's light is named with the share of its
    datasheet output it gives; otherwise the wish conflicts with the others."""
    out = []
    names = [lp.name for lp in cfg.scene.lamps]
    cal = cfg.calibrated_by
    base = {p.lamp: p.value for p in cal.parameters if p.name == "gain"} if cal else {}
    by_target = {s.target: i for i, s in enumerate(sensors) if s.target}
    tol = {s.target: 2 * s.uncertainty / math.sqrt(READS) for s in sensors if s.target}
    for target, met in wished_targets(planned):
        i = by_target.get(target)
        if not met and i is not None:
            met = dict(wished_targets(planned, tol[target]))[target]
        if met or i is None:
            continue
        shares = H[i] / max(float(H[i].sum()), 1e-12)
        full = [li for li, n in enumerate(names)
                if (planned.settings.get(n) and (planned.settings[n].level or 0) >= 0.999)
                or state.x[li] < DEAD]
        lit = [li for li in full if shares[li] > 0.1 or state.x[li] < DEAD and shares[li] > 0]
        short = any(o.error < 0 for o in planned.wishes
                    if getattr(o.wish, "target", None) == target)
        if lit and short:
            li = max(lit, key=lambda j: shares[j])
            g = state.x[li] * base.get(names[li], 1.0)
            out.append(f"'{names[li]}' gives {100 * g:.0f} % of its nominal output: the "
                       f"wish on '{target}' cannot be met")
        else:
            out.append(f"the wish on '{target}' cannot be met together with the others")
    return out


def _done(success: bool, why: str, its: list[Iteration], rows: list[dict], infeasible: list,
          log: SensorLog) -> LoopResult:
    final = {rw["target"]: rw["measured"] for rw in rows}
    msg = why + (f" after {len(its)} iteration{'s' if len(its) > 1 else ''}" if its else "")
    if infeasible:
        msg += "; " + "; ".join(infeasible)
    return LoopResult(success, msg, its, final, list(infeasible), list(log.notes))


# -- the command line (rig run --closed-loop) ---------------------------------------------------
def add_loop_arguments(p: Any) -> None:
    p.add_argument("--truth", metavar="TOML", help="the simulated rig's physical truth: its "
                   "sensors read this config's light (backend sim)")
    p.add_argument("--seed", type=int, default=0, help="--truth: seed of the sensors' noise")
    p.add_argument("--closed-loop", action="store_true", help="plan, apply, read the "
                   "[[rig.sensors]], correct the twin, re-plan, until the wishes are met")
    p.add_argument("--iterations", type=int, default=5, metavar="N",
                   help="--closed-loop: at most N iterations (default 5)")
    p.add_argument("--max-step", type=float, default=MAX_STEP, metavar="LEVEL",
                   help=f"--closed-loop: largest level change per lamp and iteration "
                   f"(default {MAX_STEP})")


def loop_json(res: LoopResult) -> dict[str, Any]:
    from rig.settings import settings_to_json

    return {"success": res.success, "message": res.message,
            "iterations": [{"iteration": it.number, "targets": it.rows,
                            "settings": settings_to_json(it.settings)["lamps"],
                            "gains": it.gains, "ambient_lux": it.ambient,
                            "left_out": it.left_out} for it in res.iterations],
            "final": {"measured": res.final, "success": res.success,
                      "infeasible": res.infeasible, "message": res.message},
            "notes": res.notes}


def loop_text(res: LoopResult) -> str:
    from rig.report import lux_text, table

    out = []
    for it in res.iterations:
        rows = [[r["target"], lux_text(r["wish"]), lux_text(r["predicted"]),
                 "-" if r["measured"] is None else lux_text(r["measured"]),
                 ("yes" if r["met"] else "no") + ("" if r["feasible"] else " (infeasible)")]
                for r in it.rows]
        gains = ", ".join(f"{n} {g:.3f}" for n, g in it.gains.items())
        out.append(f"iteration {it.number}: gains {gains}; ambient {it.ambient:.1f} lx\n"
                   + table(["target", "wish lx", "predicted lx", "measured lx", "met"], rows)
                   + "".join(f"\n  {x}" for x in it.left_out))
    out += [f"note: {n}" for n in res.notes]
    out.append(("closed loop: " if res.success else "closed loop, not all met: ")
               + res.message)
    return "\n\n".join(out)


def run_closed_loop(cfg: Any, args: Any, backends: tuple[str, ...]) -> int:
    import json

    from rig.errors import ConfigError

    if args.iterations < 1:
        raise ConfigError(f"must be >= 1, got {args.iterations}", key="--iterations")
    if not 0.0 < args.max_step <= 1.0:
        raise ConfigError(f"must lie in (0, 1], got {args.max_step:g}", key="--max-step")
    res = closed_loop(cfg, backends, args.iterations, args.max_step)
    print(json.dumps(loop_json(res), indent=2) if args.json else loop_text(res))
    return 0  # wishes the rig cannot meet are a result (as for rig plan), not an error
