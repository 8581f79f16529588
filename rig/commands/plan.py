"""Plan dimmer levels, doors and cones that meet the config's lighting brief.

Prints the lamps' settings and, per wish, what was asked and what the rig will produce;
``--out`` writes the settings JSON that `rig predict --settings` and `rig apply` read.
An infeasible brief is not an error: the best compromise is shown with what is missed and why.
``--fidelity`` plans with the set's shadows (default: the config's [scene] ``fidelity``);
``--tolerance REL`` plans at the cheapest level that meets REL for this set, and says why.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rig.brief import brief_of
from rig.calibration import add_calibration_argument, calibrated
from rig.config import Config, geometry_of, load_config
from rig.errors import ConfigError
from rig.report import lamp_setting_cells, lux_text, prediction_json, rounded, table
from rig.settings import settings_to_json
from twin.plan import PlanResult, plan


def plan_config(cfg: Config, fidelity: str | None = None, samples: int | None = None,
                seed: int = 0) -> PlanResult:
    """The plan for a loaded config (used by `rig plan` and `rig run`) at the ``fidelity``
    level (None: the config's [scene] ``fidelity``, "direct" without one), through the
    config's set geometry, with ``samples`` disc samples per probe–lamp pair at the soft
    level (None: the config's [scene] ``samples``) drawn with ``seed``."""
    _check_samples(samples)
    geo = geometry_of(cfg)
    return plan(cfg.scene, brief_of(cfg), geo, fidelity or geo.fidelity, samples=samples,
                seed=seed)


def _check_samples(samples: int | None) -> None:
    if samples is not None and samples < 1:
        raise ConfigError(f"must be >= 1, got {samples}", key="--samples")


def level_for_tolerance(cfg: Config, tolerance: float, highest: str = "bounce",
                        samples: int | None = None, seed: int = 0,
                        ) -> tuple[str, int | None, tuple[str, ...]]:
    """The cheapest fidelity level (at most ``highest``) that meets the relative
    ``tolerance`` for this config's set and targets, the disc samples per pair it needs at
    the soft level (None: no disc sampled), and why: the chooser of
    :func:`twin.fidelity.predict_at_fidelity` run on the rig with every lamp at full output
    and its cone, doors and flaps open — every pair any plan could light — so the level holds
    for whatever settings the planner then finds. "bounce" plans at "soft" (see plan)."""
    from dataclasses import replace

    from twin.fidelity import predict_at_fidelity

    if not 0.0 < tolerance < 1.0:
        raise ConfigError(f"must lie in (0, 1), got {tolerance:g}", key="--tolerance")
    _check_samples(samples)
    geo = geometry_of(cfg)
    wide = replace(cfg.scene, lamps=tuple(
        replace(lp, level=1.0, cone=None, cone_soft=0.0, doors=None, flaps=None)
        for lp in cfg.scene.lamps))
    n = geo.samples if samples is None else samples
    pred = predict_at_fidelity(wide, geo, highest, n, None, tolerance, seed=seed)
    return pred.fidelity, pred.choices.get("soft_samples") or None, pred.explanation


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with targets' lux wishes and a [brief]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE", help="write the settings JSON here")
    p.add_argument("--fidelity", choices=("direct", "shadows", "soft", "bounce"),
                   help="model level to plan at (default: the config's [scene] fidelity); "
                   "bounce plans at soft")
    p.add_argument("--tolerance", type=float, metavar="REL", help="plan at the cheapest level "
                   "that meets this relative tolerance for the set and targets (with "
                   "--fidelity: the highest level allowed), and say why")
    p.add_argument("--samples", type=int, metavar="N", help="disc samples per probe-lamp pair "
                   "at the soft level (default: the config's [scene] samples)")
    p.add_argument("--seed", type=int, default=0, help="seed of the disc samples (the same "
                   "seed gives the same plan)")
    p.add_argument("--report", metavar="HTML", help="write a self-contained HTML report: "
                   "wishes vs prediction, settings, maps, previews (rig/report_html.py)")
    add_calibration_argument(p)


def result_json(res: PlanResult, cfg: Config) -> dict[str, Any]:
    """The --json object: success, message, settings, targets (with wishes), and more."""
    pred = prediction_json(res.prediction, cfg.scene)
    by_target: dict[str, list[dict[str, Any]]] = {}
    wishes = []
    for o in res.wishes:
        d = {"kind": type(o.wish).__name__.lower(), "targets": list(o.targets),
             "wish": o.text, "measure": getattr(o.wish, "measure", "normal"),
             "predicted": rounded(o.predicted, 6), "error": rounded(o.error, 6), "met": o.met,
             "hard": bool(getattr(o.wish, "hard", False)), "unit": o.unit}
        wishes.append(d)
        for t in o.targets:
            by_target.setdefault(t, []).append(d)
    for t in pred["targets"]:
        t["wishes"] = by_target.get(t["name"], [])
    return {"success": res.success, "status": res.status, "message": res.message,
            "settings": settings_to_json(res.settings), "targets": pred["targets"],
            "wishes": wishes, "missed": list(res.missed), "binding": list(res.binding),
            "fun": res.fun, "nit": res.nit, "nfev": res.nfev, "time_s": round(res.time, 4),
            "ambient_lux": pred["ambient_lux"], "fidelity": res.fidelity}


def result_table(res: PlanResult, cfg: Config) -> str:
    rows = [[lp.name, *lamp_setting_cells(lp)]
            for lp in cfg.scene.with_settings(res.settings).lamps]
    out = [table(["lamp", "level", "cone °", "doors °", "flaps m"], rows, "lrrll")]
    wrows = []
    for o in res.wishes:
        name = " : ".join(o.targets) if len(o.targets) <= 2 else getattr(o.wish, "name", "")
        if getattr(o.wish, "measure", "normal") == "cylindrical":
            name += " (cyl.)"
        fmt = lux_text if o.unit == "lx" else (lambda x: f"{x:.3f}")
        wrows.append([name, o.text + (" (hard)" if getattr(o.wish, "hard", False) else ""),
                      fmt(o.predicted), "0" if o.met else fmt(o.error),
                      "yes" if o.met else "NO"])
    if wrows:
        out.append(table(["target", "wish", "predicted", "error", "met"], wrows, "llrrl"))
    out.append(("plan: " if res.success else "plan FAILED: ") + res.message)
    if res.binding:
        out.append("binding: " + "; ".join(res.binding))
    out.append(f"{res.nit} iterations, {res.nfev} light evaluations, {res.time:.2f} s; "
               f"ambient {lux_text(cfg.scene.ambient_lux)} lx included; fidelity: "
               f"{res.fidelity}")
    return "\n\n".join(out)


def run(args: argparse.Namespace) -> int:
    cfg = calibrated(load_config(args.config), args.calibration)
    level = getattr(args, "fidelity", None)
    samples, seed = getattr(args, "samples", None), getattr(args, "seed", 0)
    tol = getattr(args, "tolerance", None)
    choice = None
    if tol is not None:
        chosen, need, why = level_for_tolerance(cfg, tol, level or "bounce", samples, seed)
        choice = {"tolerance": tol, "level": chosen, "samples": need, "why": list(why)}
        level = chosen
        samples = samples if samples is not None else need  # --samples wins
    res = plan_config(cfg, level, samples, seed)
    if args.out:
        try:
            Path(args.out).write_text(json.dumps(settings_to_json(res.settings), indent=2)
                                      + "\n", encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot write settings: {exc.strerror or exc}",
                              file=args.out) from None
    if args.report:
        from rig.report_html import write_report
        write_report(args.report, cfg, res, progress=not args.json)
    if args.json:
        obj = result_json(res, cfg)
        if choice is not None:
            obj["fidelity_choice"] = choice
        print(json.dumps(obj, indent=2))
    else:
        print(result_table(res, cfg))
        if choice is not None:
            print(f"fidelity for a tolerance of {tol:g}: {choice['level']}\n  "
                  + "\n  ".join(choice["why"]))
    return 0
