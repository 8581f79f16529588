"""Plan the config's brief and apply it to the rig (default: the in-process simulated rig).

Prints, per lamp, the planned settings beside what the devices report, and per target the
predicted illuminance of the plan beside the prediction from the device-reported state.
"""

from __future__ import annotations

import argparse
import json
import sys

from rig import api
from rig.apply import reported_settings
from rig.calibration import add_calibration_argument
from rig.closed_loop import add_loop_arguments, run_closed_loop
from rig.commands.apply import (
    add_common,
    apply_and_report_interrupt,
    options,
    outcome_table,
    result_json,
)
from rig.commands.common import load
from rig.errors import ApplyError
from rig.measure import sensor_lux
from rig.patch import rig_patch
from rig.report import lux_text, table
from twin.wording import count

DEFAULT_BACKEND = "sim"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with a brief and a [rig] patch")
    add_common(p, DEFAULT_BACKEND)
    add_calibration_argument(p)
    add_loop_arguments(p)


def run(args: argparse.Namespace) -> int:
    cfg = load(args.config, args.calibration)
    patch = rig_patch(cfg)
    from rig.backends import check_backends
    from rig.measure import simulated_truth

    check_backends(options(args, DEFAULT_BACKEND).backends, patch)

    simulated_truth(cfg, args.truth, options(args, DEFAULT_BACKEND).backends, args.seed,
                    args.sensor_bias)
    if args.closed_loop:
        return run_closed_loop(cfg, args, options(args, DEFAULT_BACKEND).backends)
    try:
        plan = api.plan(cfg)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: say what the rig got (nothing yet)
        print("rig: interrupted while planning; nothing was sent to the rig", file=sys.stderr)
        raise
    settings, planned, note = plan.settings, plan.prediction.prediction, f"plan: {plan.message}"
    res = apply_and_report_interrupt(patch, cfg.scene, settings, options(args, DEFAULT_BACKEND),
                                     as_json=args.json)
    if res.requests:
        if args.json:
            print(json.dumps(result_json(res), indent=2))
        else:
            print("\n".join(res.requests))
        return 0
    scene = cfg.scene.with_settings(settings)
    got = api.predict_as_planned(plan, reported_settings(res, scene)).prediction
    rows = []
    for i, t in enumerate(cfg.scene.targets):
        rows.append([t.name, "-" if t.lux is None else lux_text(t.lux),
                     lux_text(planned.lux[i]), lux_text(got.lux[i]),
                     f"{100 * (got.lux[i] - planned.lux[i]) / max(planned.lux[i], 1e-12):+.2f}%"])
    measured, notes = sensor_lux(cfg, options(args, DEFAULT_BACKEND).backends)
    if args.json:
        out = result_json(res)
        out["plan"] = note
        out["targets"] = {r[0]: {"wish": t.lux, "lux_planned": float(planned.lux[i]),
                                 "lux_from_devices": float(got.lux[i])}
                          for i, (r, t) in enumerate(zip(rows, cfg.scene.targets, strict=True))}
        for name, lux in measured.items():
            out["targets"][name]["lux_measured"] = lux
        if notes:
            out["sensor_notes"] = notes
        print(json.dumps(out, indent=2))
    else:
        print(note)
        print(outcome_table(res))
        print()
        head = ["target", "wish lx", "predicted lx", "from device state lx", "diff"]
        if measured:
            head.append("measured lx")
            rows = [r + ["-" if measured.get(r[0]) is None else lux_text(measured[r[0]])]
                    for r in rows]
        print(table(head, rows))
        for n in res.notes + notes:
            print(f"note: {n}")
        print(f"{res.message}; {count(res.retries, 'retry', 'retries')}; {res.elapsed_s:.2f} s")
    if not res.success:
        raise ApplyError(res.message, result=res)
    return 0
