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
from twin.calibration import AMBIENT
from twin.scene import LampSetting, Target
from twin.tracking import GainState, evidence_std, initial_state, update
from twin.wording import count

#: largest level change per lamp and iteration after the first [1]
MAX_STEP = 0.25
#: readings of every sensor per iteration (their mean is used)
READS = 3
#: a gain below this is a dead lamp
DEAD = 0.05
#: a gain [1] / the ambient [lx] that the loop's readings alone fix to this is determined
KNOWN_GAIN = 0.05
KNOWN_AMBIENT_LX = 5.0
#: the twin's errors the tracker does not follow (dimmer curves, aims), relative to the
#: light at a sensor, for what the readings determine
MODEL_REL = 0.02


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
    ``final`` measured lux per target, ``infeasible`` sentences, sensor ``notes``, and
    what the loop knows of each gain and the ambient (:func:`parameters`)."""

    success: bool
    message: str
    iterations: list[Iteration]
    final: dict[str, float]
    infeasible: list[str]
    notes: list[str]
    parameters: list[dict[str, Any]] = field(default_factory=list)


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


@dataclass
class _Run:
    """What every step of a closed loop reads and writes."""

    cfg: Any
    patch: Any
    backends: tuple[str, ...]
    sensors: tuple
    places: list
    level: str
    buses: Any
    log: SensorLog
    reads: int
    state: GainState
    evidence: list = field(default_factory=list)

    def observe(self, settings: dict[str, LampSetting], when: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Any]:
        """Apply ``settings``, read every sensor: (H (S, L) at unit gain at the state the
        devices report, mean readings z, their σ r, which answered, the update)."""
        from rig.api import predict_at_level

        res = apply_state(self.patch, self.cfg.scene, settings, self.backends)
        scene = self.cfg.scene.with_settings(settings)
        scene = scene.with_settings(reported_settings(res, scene))
        probe = replace(scene, targets=tuple(Target(n, tuple(p), tuple(nm))
                                             for n, p, nm in self.places))
        H = predict_at_level(self.cfg, probe, self.level).per_lamp
        z, r, ok = _mean_readings(self.buses, self.sensors, self.log, when, self.reads,
                                  self.patch.retries)
        upd = update(self.state, H[ok], z[ok], r[ok])
        # what the reading tells, with the twin's untracked errors (dimmer curves, aims:
        # MODEL_REL of the light) beside the sensor's: a gain seen only through the small
        # changes of a bounded step is not determined
        sd = np.hypot(r[ok], MODEL_REL * z[ok])[upd.used]
        rows = np.column_stack([H[ok], np.ones(int(ok.sum()))])[upd.used] / sd[:, None]
        self.evidence.append(rows)
        self.state = upd.state
        return H, z, r, ok, upd


def excitation(scene: Any) -> list[tuple[str, dict[str, LampSetting]]]:
    """The measured steps of ``--excite``: every lamp off (the ambient), then each lamp
    alone at full — one unknown more per step, so every gain is determined."""
    off = {lp.name: LampSetting(level=0.0) for lp in scene.lamps}
    return [("all off", off)] + [(f"'{lp.name}' alone at full",
                                  {**off, lp.name: LampSetting(level=1.0)})
                                 for lp in scene.lamps]


def closed_loop(cfg: Any, backends: tuple[str, ...], iterations: int = 5,
                max_step: float = MAX_STEP, reads: int = READS, excite: bool = False
                ) -> LoopResult:
    """Run the closed loop on the rig of ``cfg`` (see the module docstring); ``excite``
    first runs the measured steps of :func:`excitation`."""
    sensors = need_sensors(cfg, "--closed-loop")
    patch = rig_patch(cfg)
    places = [(s.name, *sensor_place(s, cfg.scene)) for s in sensors]
    wished = {s.name: t.lux for s in sensors for t in cfg.scene.targets
              if s.target == t.name and t.lux is not None}
    its: list[Iteration] = []
    infeasible: list[str] = []
    fid = cfg.geometry.fidelity
    level = "soft" if fid == "bounce" else fid
    settings, _ = _plan(cfg, cfg.scene, set())
    applied: dict[str, LampSetting] = {}
    best = math.inf
    with rig_session(patch, sensors, backends, "rig run --closed-loop"), \
            SensorBuses(sensors, backends) as buses:
        run = _Run(cfg, patch, backends, sensors, places, level, buses, SensorLog(), reads,
                   _prior(cfg))
        for title, st in excitation(cfg.scene) if excite else []:
            run.observe(st, f"in the excitation step {title}")
        for k in range(1, iterations + 1):
            if applied:
                settings = _bounded(settings, applied, max_step)
            state = run.state
            H, z, r, ok, upd = run.observe(settings, f"in iteration {k}")
            applied = settings
            pred = state.x[-1] + H @ state.x[:-1]
            gated = [s for s, u in zip(np.array(sensors)[ok], upd.used, strict=True) if not u]
            left = _gated_notes(run.log, gated, sensors, z, pred, k)
            rows, worst = _rows(sensors, wished, pred, z, ok, reads, gated, infeasible)
            its.append(Iteration(k, rows, settings, run.state.gains, run.state.ambient, left))
            if all(rw["met"] for rw in rows if rw["feasible"] and rw["measured"] is not None):
                return _done(True, "every feasible wish with a sensor is met within "
                             "its sensor's uncertainty", its, rows, infeasible, run)
            if worst >= best * 0.98 and k > 1:
                return _done(False, "an iteration no longer improves the wishes", its, rows,
                             infeasible, run)
            best = min(best, worst)
            twin = _twin(cfg.scene.with_settings(settings), run.state)
            settings, planned = _plan(cfg, twin, set())
            infeasible = _infeasible(cfg, run.state, planned, H, sensors)
            if infeasible:
                relax = {t for t in wished_targets(planned) if f"'{t[0]}' cannot" in
                         " ".join(infeasible)}
                settings, _ = _plan(cfg, twin, {t for t, _ in relax})
    return _done(False, f"stopped after {count(iterations, 'iteration')}", its, its[-1].rows,
                 infeasible, run)


def _gated_notes(log: SensorLog, gated: list, sensors: tuple, z: np.ndarray,
                 pred: np.ndarray, k: int) -> list[str]:
    """The iteration's sentences for sensors that disagree with the twin far beyond their
    uncertainty (left out of the update); each sensor also goes to the log once."""
    left = [f"sensor '{s.name}' reads {z[i]:.4g} lx where the twin predicts "
            f"{pred[i]:.4g} lx: left out of iteration {k}"
            for s in gated for i in [sensors.index(s)]]
    for line in left:
        if line.split(" reads")[0] not in " ".join(log.notes):
            log.notes.append(line.replace(f" of iteration {k}", " (disagrees with "
                                          "the twin far beyond its uncertainty)"))
    return left


def _mean_readings(buses: SensorBuses, sensors: tuple, log: SensorLog, when: str, reads: int,
                   retries: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of ``reads`` readings per sensor [lx], its standard deviation u·z/√reads [lx],
    and which sensors gave all their readings."""
    got: dict[str, list[float]] = {s.name: [] for s in sensors}
    for _ in range(reads):
        for rd in read_all(buses, sensors, log, when, retries):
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
        feasible = met or not any(t.endswith(f"the wish on '{s.target}' cannot be met")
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
          run: _Run) -> LoopResult:
    final = {rw["target"]: rw["measured"] for rw in rows}
    # a wish the last plan gave up on but the sensor shows met is not called infeasible
    infeasible = [t for t in infeasible if not any(
        rw["met"] and f"the wish on '{rw['target']}' cannot" in t for rw in rows)]
    success = success and not infeasible
    msg = why + (f" after {len(its)} iteration{'s' if len(its) > 1 else ''}" if its else "")
    if infeasible:
        msg += "; " + "; ".join(infeasible)
    return LoopResult(success, msg, its, final, list(infeasible), list(run.log.notes),
                      parameters(run))


def parameters(run: _Run) -> list[dict[str, Any]]:
    """What the loop knows of each gain and the ambient, and from where: ``value`` and
    ``std`` (the tracker's), ``std_from_sensors`` (what the loop's readings alone fix,
    :func:`twin.tracking.evidence_std`; None: nothing), ``determined`` (the readings alone
    fix it within :data:`KNOWN_GAIN` / :data:`KNOWN_AMBIENT_LX`), ``source`` ("sensors",
    "calibration" or "prior") and the ``reason`` when the sensors do not determine it.
    Gains are relative to the twin the loop started from (the calibrated one, if any)."""
    st = run.state
    rows = np.vstack(run.evidence) if run.evidence else np.zeros((0, len(st.x)))
    ev, std = evidence_std(rows), st.std()
    rank = int(np.linalg.matrix_rank(rows)) if rows.size else 0
    cal = run.cfg.calibrated_by
    fitted = {(p.lamp, p.name): p.std for p in cal.parameters if p.fitted} if cal else {}
    seen = f"{count(len(run.sensors), 'sensor')} at {count(len(run.evidence), 'setting')}"
    out = []
    for j, lamp in enumerate([*st.lamps, None]):
        name = "gain" if lamp is not None else AMBIENT
        limit = KNOWN_GAIN if lamp is not None else max(KNOWN_AMBIENT_LX, 0.1 * st.x[-1])
        det = bool(ev[j] <= limit)
        short = _why_not_determined(seen, rank, len(st.x), bool(np.isfinite(ev[j])))
        if det:
            source, reason = "sensors", None  # as far as the twin's other parameters hold
        elif (lamp, name) in fitted:
            source = "calibration"
            reason = (f"not determined by the loop's readings ({short}): known from the "
                      f"calibration, ±{fitted[(lamp, name)]:.2g}")
        else:
            source = "prior"
            reason = (f"not determined ({short}): its value is the prior's guess and only the "
                      "predictions at the sensors hold; start from `rig calibrate --measure` "
                      "(--calibration FILE) or run with --excite")
        out.append({"lamp": lamp, "name": name, "value": float(st.x[j]),
                    "std": float(std[j]),
                    "std_from_sensors": float(ev[j]) if np.isfinite(ev[j]) else None,
                    "determined": det, "source": source, "reason": reason})
    return out


def _why_not_determined(seen: str, rank: int, n: int, loose: bool) -> str:
    """Why the readings ``seen`` ("4 sensors at 3 settings") do not determine a parameter:
    they leave a direction of the ``n`` unknowns open (rank < n), or fix it only ``loose``ly."""
    if loose:
        return (f"{seen} fix it only loosely (a gain counts as determined within "
                f"±{KNOWN_GAIN:g} from the sensors alone, the ambient within "
                f"±max({KNOWN_AMBIENT_LX:g} lx, 10 %)): the settings differ too little to "
                "tell the lamps' shares apart")
    return (f"{seen} fix {count(rank, 'combination')} of the {count(n, 'unknown')} (the light "
            "at each sensor, "
            "not each lamp's share of it)")


def parameters_text(params: list[dict[str, Any]]) -> str:
    """One line per source: which gains (and the ambient) the sensors determined, which
    the calibration holds, which are only predicted (with what the sensors alone fix) —
    with each reason once."""
    def label(p: dict) -> str:
        name = "the ambient" if p["lamp"] is None else f"gain of '{p['lamp']}'"
        ev = p["std_from_sensors"]
        if p["determined"] or ev is None:
            return name
        return name + f" (±{ev:.2g}{' lx' if p['lamp'] is None else ''} from the sensors)"

    out = []
    for source, head in (("sensors", "determined by the sensors (given the twin's dimmer "
                          "curves and aims, which the loop does not track)"),
                         ("calibration", "from the calibration, not the sensors"),
                         ("prior", "NOT determined, only predicted at the sensors")):
        ps = [p for p in params if p["source"] == source]
        if ps:
            whys = dict.fromkeys(p["reason"] for p in ps) if source == "prior" else {}
            out.append(f"{head}: {', '.join(label(p) for p in ps)}"
                       + "".join(f"\n  {why}" for why in whys if why))
    return "\n".join(out)


# -- the command line (rig run --closed-loop) ---------------------------------------------------
def add_loop_arguments(p: Any) -> None:
    p.add_argument("--truth", metavar="TOML", help="the simulated rig's physical truth: its "
                   "sensors read this config's light (backend sim)")
    p.add_argument("--seed", type=int, default=0, help="--truth: seed of the sensors' noise")
    p.add_argument("--sensor-bias", type=float, default=0.0, metavar="FRAC",
                   help="--truth: each simulated sensor's calibration error, relative 1 "
                   "sigma, drawn once per sensor (seeded; default 0)")
    p.add_argument("--closed-loop", action="store_true", help="plan, apply, read the "
                   "[[rig.sensors]], correct the twin, re-plan, until the wishes are met")
    p.add_argument("--iterations", type=int, default=5, metavar="N",
                   help="--closed-loop: at most N iterations (default 5)")
    p.add_argument("--excite", action="store_true", help="--closed-loop: first measure "
                   "all lamps off, then each lamp alone at full (the light changes visibly), "
                   "so that every lamp's gain is determined, not only the light at the "
                   "sensors")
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
            "parameters": res.parameters,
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
    if res.parameters:
        out.append(parameters_text(res.parameters))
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
    res = closed_loop(cfg, backends, args.iterations, args.max_step,
                      excite=args.excite)
    print(json.dumps(loop_json(res), indent=2) if args.json else loop_text(res))
    return 0  # wishes the rig cannot meet are a result (as for rig plan), not an error
