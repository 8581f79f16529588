"""Apply a settings file to the rig: stage, commit together, verify, await motion.

Limits are checked before anything is sent; `--dry-run` prints the exact requests instead.
`--backend URL` replaces the patch's buses of that kind (repeatable; `sim` replaces all),
`--backend BUS=URL` one bus of the patch (BUS: its URL, with or without the ?options).
Several settings files are fired in order and merged as a console does: a lamp's level is
the highest any of them sets (HTP), every other field the last one's that sets it (LTP).
`--blackout` takes every lamp's intensity to 0 and leaves everything else as it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any

from rig.apply import (
    ApplyResult,
    Options,
    apply_blackout,
    apply_settings,
    describe_twin,
    progress_stream,
    recover_cue,
)
from rig.apply_cues import merge_cues
from rig.backends import BACKEND_HELP, check_backends
from rig.calibration import add_calibration_argument, calibrated
from rig.config import load_config
from rig.errors import ApplyError, ConfigError
from rig.interrupts import Interrupted, held
from rig.patch import RigPatch, rig_patch
from rig.report import table
from rig.settings import load_settings
from twin.scene import LampSetting, Scene
from twin.wording import count


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("settings", nargs="*",
                   help="settings JSON (level, cone_deg, flaps, doors_deg, aim per lamp); "
                        "several: fired in this order and merged, level highest-takes-"
                        "precedence, the rest latest-takes-precedence")
    p.add_argument("--config", required=True, help="rig config (TOML) with a [rig] patch")
    p.add_argument("--recover", action="store_true",
                   help="instead of a settings file: roll every lamp that an unfinished "
                        "apply left behind forward to that apply's cue")
    p.add_argument("--blackout", action="store_true",
                   help="instead of a settings file: every patched lamp's intensity to 0; "
                        "DMX slots other than intensity stay as last sent (a holding "
                        "park over them), "
                        "Modbus motors where the nodes have them")
    add_common(p)
    add_calibration_argument(p)


def add_common(p: argparse.ArgumentParser, default_backend: str | None = None) -> None:
    help_ = BACKEND_HELP
    if default_backend:
        help_ += f"; default {default_backend}"
    p.add_argument("--backend", action="append", metavar="URL", help=help_)
    p.add_argument("--dry-run", action="store_true", help="print the requests, send nothing")
    p.add_argument("--no-wait", action="store_true", help="do not wait for motion and fades")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def options(args: argparse.Namespace, default_backend: str | None = None) -> Options:
    backends = tuple(args.backend or ([default_backend] if default_backend else []))
    if "config" in backends:
        backends = ()
    return Options(backends=backends, dry_run=args.dry_run, wait=not args.no_wait,
                   progress=None if args.json else progress_stream())


def outcome_table(res: ApplyResult) -> str:
    rows = []
    for o in res.lamps.values():
        rows.append([o.name, o.address, describe_twin(o.commanded_twin),
                     describe_twin(o.reported_twin), o.state + (f" [{', '.join(o.faults)}]"
                                                                if o.faults else "")])
    return table(["lamp", "device", "commanded", "device-reported", "state"], rows, "lllll")


def result_json(res: ApplyResult) -> dict[str, Any]:
    return {"success": res.success, "message": res.message, "committed": res.committed,
            "retries": res.retries, "elapsed_s": round(res.elapsed_s, 4),
            "requests": res.requests, "notes": res.notes,
            "lamps": {n: {"device": o.address, "phase": o.phase, "state": o.state,
                          "error": o.error, "commanded": o.commanded,
                          "commanded_twin": o.commanded_twin, "reported": o.reported,
                          "reported_twin": o.reported_twin, "faults": list(o.faults)}
                      for n, o in res.lamps.items()}}


def print_result(res: ApplyResult, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result_json(res), indent=2))
    elif res.requests:
        print("\n".join(res.requests))
    else:
        print(outcome_table(res))
        for n in res.notes:
            print(f"note: {n}")
        print(f"{res.message}; {count(res.retries, 'retry', 'retries')}; {res.elapsed_s:.2f} s")


def apply_and_report_interrupt(patch: RigPatch, scene: Scene,
                               settings: dict[str, LampSetting] | None, opt: Options,
                               as_json: bool = False) -> ApplyResult:
    """apply_settings (``settings`` None: recover_cue, or apply_blackout with
    ``opt.blackout``); on Ctrl-C or SIGTERM, print what
    each lamp holds (the table, or the JSON object) and say on stderr what state the rig
    is in, then re-raise."""
    try:
        if settings is None and opt.blackout:
            return apply_blackout(patch, scene, opt)
        if settings is None:
            return recover_cue(patch, scene, opt)
        return apply_settings(patch, scene, settings, opt)
    except Interrupted as exc:
        if isinstance(exc.result, ApplyResult) and exc.result.lamps:
            if not as_json and exc.result.committed:
                print(outcome_table(exc.result))
            elif as_json:
                print(json.dumps(result_json(exc.result), indent=2))
        if str(exc):
            print(f"\nrig: {exc}", file=sys.stderr)
        raise


def run(args: argparse.Namespace) -> int:
    if (bool(args.settings) + args.recover + args.blackout != 1
            or args.recover and args.dry_run):
        raise ConfigError("give a settings file, or --recover (without --dry-run), or "
                          "--blackout", where="rig apply")
    with held() as hits:  # reading (and importing) is cut short only where it is safe
        cfg = calibrated(load_config(args.config), args.calibration)
        patch = rig_patch(cfg)
        settings = None if not args.settings else merge_cues(
            [load_settings(f, cfg.scene) for f in args.settings])
    if hits:
        raise ConfigError("interrupted while reading the config; nothing was sent",
                          where="rig apply")
    opt = dataclasses.replace(options(args), blackout=args.blackout)
    check_backends(opt.backends, patch)
    res = apply_and_report_interrupt(patch, cfg.scene, settings, opt, as_json=args.json)
    print_result(res, args.json)
    if not res.success:
        raise ApplyError(res.message, result=res)
    return 0
