"""Calibrate the twin from lux readings: gains, dimmer exponents, aims and the ambient.

`--sequence` prints the measurement sequence (which lamps at which levels, where to hold the
meter; `--out` writes it as a readings file to fill in); `--readings FILE --out CAL` fits the
calibration to a filled-in readings file. See docs/calibration.md.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from rig.backends import BACKEND_HELP, check_backends
from rig.calibration import calibration_json, parameter_json, write_json
from rig.config import load_config
from rig.errors import ConfigError, RigError
from rig.outfile import check_data_name
from rig.readings import METER_CLASSES, load_readings
from rig.report import table
from rig.settings import settings_to_json
from twin.wording import count


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--sequence", action="store_true",
                      help="print the measurement sequence (--out: as a readings file)")
    what.add_argument("--readings", metavar="FILE", help="readings JSON to calibrate from")
    what.add_argument("--measure", action="store_true",
                      help="run the sequence through the rig and its [[rig.sensors]]")
    p.add_argument("--out", metavar="FILE",
                   help="where to write the sequence (readings template) or the calibration")
    p.add_argument("--meter", choices=tuple(METER_CLASSES), default="B",
                   help="meter class written into the sequence's readings template (default B)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--backend", action="append", metavar="URL",
                   help=f"--measure: {BACKEND_HELP}; default sim")
    p.add_argument("--truth", metavar="TOML",
                   help="--measure on the simulated rig: the physical truth its sensors read")
    p.add_argument("--seed", type=int, default=0, help="--truth: seed of the sensors' noise")
    p.add_argument("--sensor-bias", type=float, default=0.0, metavar="FRAC",
                   help="--truth: each simulated sensor's calibration error, relative 1 "
                   "sigma, drawn once per sensor (seeded; default 0)")


def run(args: argparse.Namespace) -> int:
    check_data_name(args.out, "--out", "JSON")
    cfg = load_config(args.config)
    if args.sequence:
        return _sequence(cfg, args)
    if args.readings:
        readings, meter = load_readings(args.readings, cfg.scene)
        return _calibrate(cfg, readings, meter.to_json(), args.readings, args)
    from rig.measure import measure_sequence, simulated_truth

    backends = tuple(args.backend or ["sim"])
    backends = () if "config" in backends else backends
    check_backends(backends, cfg.patch)
    simulated_truth(cfg, args.truth, backends, args.seed, args.sensor_bias)
    readings, meter, notes = measure_sequence(cfg, backends)
    return _calibrate(cfg, readings, meter, None, args, notes)


# -- the sequence ---------------------------------------------------------------------------
def sequence_json(cfg: Any, steps: tuple, meter: str) -> dict[str, Any]:
    """The sequence as a readings file with every value left to fill in (null)."""
    from twin.sequence import hand_time_s

    readings = []
    for k, st in enumerate(steps):
        r: dict[str, Any] = {"title": st.title,
                             "settings": {"lamps": settings_to_json(st.settings)["lamps"]},
                             "lux": {p.name: None for p in st.places if p.target}}
        pts = [{"name": p.name, "position": list(p.position),
                "normal": [round(v, 4) for v in p.normal], "lux": None}
               for p in st.places if not p.target]
        if pts:
            r["points"] = pts
        r["id"] = k + 1
        readings.append(r)
    n = sum(len(s.places) for s in steps)
    return {"version": 1, "config": cfg.path, "meter": {"class": meter},
            "instructions": (f"{count(len(steps), 'rig state')}, "
                             f"{count(n, 'meter reading')}, about "
                             f"{hand_time_s(steps) / 60:.0f} min by hand. Set the rig as each "
                             "reading says (lamps not named stay as configured), hold the "
                             "meter at each place with its sensor facing along 'normal', and "
                             "write what it shows [lx] in place of null."),
            "time_by_hand_min": round(hand_time_s(steps) / 60, 1),
            "readings": readings}


def _sequence(cfg: Any, args: argparse.Namespace) -> int:
    from twin.sequence import design_sequence, hand_time_s

    steps = design_sequence(cfg.scene)
    obj = sequence_json(cfg, steps, args.meter)
    if args.out:
        write_json(args.out, obj, "sequence")
    if args.json:
        print(json.dumps(obj, indent=2))
        return 0
    rows = []
    for k, st in enumerate(steps):
        for j, p in enumerate(st.places):
            where = p.name if p.target else (
                f"{p.name} at [{', '.join(f'{v:.2f}' for v in p.position)}] facing "
                f"[{', '.join(f'{v:.2f}' for v in p.normal)}]")
            rows.append([str(k + 1) if j == 0 else "", st.title if j == 0 else "", where])
    print(table(["#", "rig state", "meter place"], rows, "lll"))
    n = sum(len(s.places) for s in steps)
    print(f"{count(len(steps), 'rig state')}, {count(n, 'reading')}: about "
          f"{hand_time_s(steps) / 60:.0f} min "
          "by hand" + (f"; wrote {args.out} (fill in the lux values)" if args.out else ""))
    return 0


# -- the fit --------------------------------------------------------------------------------
def fit_json(fit: Any, written: str | None) -> dict[str, Any]:
    """The --json object: success, message, parameters, residuals, outliers, undetermined."""
    res = [{"reading": r.reading + 1, "target": r.place, "measured": r.measured,
            "predicted": round(r.predicted, 6), "normalised": round(r.normalised, 4),
            "outlier": r.outlier} for r in fit.residuals]
    return {"success": fit.success, "status": fit.status, "message": fit.message,
            "parameters": [parameter_json(p) for p in fit.parameters],
            "undetermined": [{"lamp": p.lamp, "name": p.name, "reason": p.reason}
                             for p in fit.parameters if not p.fitted],
            "residuals": res,
            "outliers": [dict(r, message=m) for r, m in
                         zip([x for x in res if x["outlier"]], fit.outliers, strict=True)],
            "chi2": round(fit.chi2, 6), "dof": fit.dof, "nfev": fit.nfev,
            "time_s": round(fit.time, 4), "calibration": written}


def fit_table(fit: Any) -> str:
    rows = []
    for p in fit.parameters:
        if p.fitted:
            val = f"{p.value:.4g} ± {p.std:.2g}"
        else:
            val = f"{p.value:.4g} (nominal)"
        rows.append([p.lamp or "(ambient)", p.name, val, f"{p.nominal:.4g}",
                     "" if p.fitted else p.reason])
    out = [table(["lamp", "parameter", "value", "nominal", "not fitted because"], rows,
                 "llrrl")]
    if fit.outliers:
        out.append("outliers:\n  " + "\n  ".join(fit.outliers))
    z = [abs(r.normalised) for r in fit.residuals if not r.outlier]
    if z:
        worst = max((r for r in fit.residuals if not r.outlier), key=lambda r: abs(r.normalised))
        rms = math.sqrt(sum(x * x for x in z) / len(z))
        out.append(f"residuals: rms {rms:.2f} sigma; largest {worst.normalised:+.2f} sigma "
                   f"(reading #{worst.reading + 1} at '{worst.place}')")
    out.append(("calibration: " if fit.success else "calibration FAILED: ") + fit.message)
    return "\n\n".join(out)


def _calibrate(cfg: Any, readings: Any, meter: dict[str, Any], source: str | None,
               args: argparse.Namespace, notes: tuple[str, ...] = ()) -> int:
    from twin.calibration import fit

    if args.out is None and not args.json:
        raise ConfigError("give --out FILE for the calibration (or --json to only see it)",
                          key="--out")
    res = fit(cfg.scene, readings, geometry=cfg.geometry)
    written = None
    if res.success and args.out:
        write_json(args.out, calibration_json(res, cfg, meter, source), "calibration")
        written = args.out
    if args.json:
        obj = fit_json(res, written)
        obj["notes"] = list(notes)
        print(json.dumps(obj, indent=2))
    else:
        for n in notes:
            print(n)
        print(fit_table(res))
        if written:
            print(f"wrote {written}")
    if not res.success:
        raise RigError(f"calibration failed: {res.message}; nothing written")
    return 0
