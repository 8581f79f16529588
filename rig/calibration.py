"""Calibration files (JSON): the fitted parameters of a rig, and applying them to a config.

    {"version": 1, "kind": "lamprig-calibration", "date": "2026-12-18T19:40:00Z",
     "config": {"path": "configs/studio.toml", "ambient_lux": 20.0,
                "lamps": {"key": {"intensity_cd": 12000.0, "position": [...], "aim": [...],
                                  "concentration": 19.9}, ...}},
     "meter": {"class": "B", "uncertainty": 0.05},
     "readings": {"count": 95, "outliers": [...]},
     "success": true, "message": "...",
     "parameters": [{"lamp": "key", "name": "gain", "value": 0.71, "std": 0.015,
                     "nominal": 1.0, "fitted": true, "reason": null}, ...]}

A calibration holds for the rig it was made for: :func:`check_matches` refuses a config
whose lamps differ from the ones recorded (names, intensity, position, aim, concentration).
:func:`apply_calibration` turns a config and a calibration into the calibrated config (the
one function the command line and ``rig.load(path, calibration=...)`` share). A config may
name its calibration: ``[calibration] file = "calibration.json"`` (relative to the config).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rig.config import Config
from rig.errors import ConfigError
from rig.section import Section
from rig.userfile import load_json
from twin.calibration import AMBIENT, LAMP_PARAMS, CalibrationFit, Parameter, calibrated_scene
from twin.scene import Lamp

KIND = "lamprig-calibration"
#: relative tolerance of the lamp fingerprint comparison
MATCH_RTOL = 1e-6


@dataclass(frozen=True)
class CalibrationRef:
    """The config's ``[calibration]`` section: the ``file`` it names (resolved against the
    config's directory)."""

    file: str


@dataclass(frozen=True)
class Calibration:
    """A loaded calibration file: ``parameters``, what it was made for (``config_path``,
    ``lamps`` fingerprints), ``meter``, ``date``, and where it came from (``path``)."""

    path: str
    date: str
    config_path: str
    lamps: dict[str, dict[str, Any]]
    meter: dict[str, Any]
    parameters: tuple[Parameter, ...]
    message: str = ""


def parse_calibration_section(sec: Section, cfg: Any) -> CalibrationRef:
    """SECTION_PARSERS["calibration"]: ``[calibration] file = "..."``."""
    f = sec.string("file")
    if not f:
        raise sec.error("file", "must name a calibration file")
    sec.finish(extra_allowed=("comment",))
    base = Path(cfg.path).parent
    return CalibrationRef(str(Path(f) if Path(f).is_absolute() else base / f))


def fingerprint(lamp: Lamp) -> dict[str, Any]:
    """What a calibration is relative to, per lamp: nominal intensity [cd], position [m],
    unit aim, Warn concentration."""
    aim = np.asarray(lamp.aim, float)
    aim = aim / np.linalg.norm(aim)
    return {"intensity_cd": lamp.intensity_cd, "position": list(lamp.position),
            "aim": [round(float(v), 12) for v in aim], "concentration": lamp.concentration}


def calibration_json(fit: CalibrationFit, cfg: Config, meter: dict[str, Any],
                     readings_file: str | None = None, date: str | None = None
                     ) -> dict[str, Any]:
    """The calibration file's object for ``fit`` of ``cfg`` (see the module docstring)."""
    return {
        "version": 1, "kind": KIND,
        "date": date or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "config": {"path": cfg.path, "ambient_lux": cfg.scene.ambient_lux,
                   "lamps": {lp.name: fingerprint(lp) for lp in cfg.scene.lamps}},
        "meter": meter,
        "readings": {"file": readings_file, "count": len(fit.residuals),
                     "outliers": list(fit.outliers)},
        "success": fit.success, "message": fit.message,
        "parameters": [parameter_json(p) for p in fit.parameters],
    }


def parameter_json(p: Parameter) -> dict[str, Any]:
    return {"lamp": p.lamp, "name": p.name, "value": p.value,
            "std": None if math.isnan(p.std) else p.std, "nominal": p.nominal,
            "fitted": p.fitted, "reason": p.reason or None}


def write_json(path: str, obj: dict[str, Any], what: str) -> None:
    """Write ``obj`` as JSON to ``path``; a failure is one line naming the file."""
    try:
        Path(path).write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write the {what}: {exc.strerror or exc}", file=path) \
            from None


def load_calibration(path: str | Path) -> Calibration:
    """Read and check the calibration file at ``path``."""
    fname = str(path)
    data = load_json(path)
    top = Section(data, fname, "")
    if top.string("kind", KIND) != KIND:
        raise top.error("kind", f"is not a calibration file (kind must be '{KIND}')")
    top.integer("version", 1, lo=1, hi=1)
    made = top.table("config", where="config")
    lamps = made.table("lamps", where="config: lamps")
    prints = {n: _fingerprint(lamps.table(n, where=f"config: lamp '{n}'")) for n in
              lamps.keys()}
    params = tuple(_parameter(s, set(prints)) for s in top.tables("parameters", "parameter"))
    out = Calibration(path=fname, date=top.string("date", ""),
                      config_path=made.string("path", ""), lamps=prints,
                      meter=top.raw("meter", {}), parameters=params,
                      message=top.string("message", ""))
    return out


def _fingerprint(s: Section) -> dict[str, Any]:
    out = {"intensity_cd": s.number("intensity_cd", lo=0.0), "position": s.vector("position"),
           "aim": s.vector("aim", nonzero=True),
           "concentration": s.number("concentration", lo=0.0)}
    s.finish()
    return out


def _parameter(s: Section, lamps: set[str]) -> Parameter:
    lamp = s.raw("lamp")
    name = s.string("name", choices=(*LAMP_PARAMS, AMBIENT))
    if (lamp is None) != (name == AMBIENT):
        raise s.error("lamp", "must be null for ambient_lux and a lamp name otherwise")
    if lamp is not None and lamp not in lamps:
        raise s.error("lamp", f"'{lamp}' is not among the calibrated lamps")
    value = s.number("value")
    std = s.raw("std", None)
    std = math.nan if std is None else s.check_number("std", std, lo=0.0)
    nominal = s.number("nominal")
    fitted = s.boolean("fitted", True)
    reason = s.raw("reason", None) or ""
    s.finish()
    return Parameter(lamp, name, value, std, nominal, fitted, str(reason))


def check_matches(cal: Calibration, cfg: Config) -> None:
    """Refuse a config whose lamps are not the ones ``cal`` was made for."""
    have = {lp.name: fingerprint(lp) for lp in cfg.scene.lamps}
    head = f"was made for {cal.config_path or 'another config'}"
    missing = sorted(set(cal.lamps) - set(have))
    extra = sorted(set(have) - set(cal.lamps))
    if missing or extra:
        parts = ([f"lamps {', '.join(missing)} are not in {cfg.path}"] if missing else []) + \
            ([f"{cfg.path} has lamps {', '.join(extra)} it does not calibrate"] if extra else [])
        raise ConfigError(f"{head}, whose lamps differ: {'; '.join(parts)}", file=cal.path)
    for name, want in cal.lamps.items():
        got = have[name]
        for key, w in want.items():
            if not np.allclose(np.asarray(got[key], float), np.asarray(w, float),
                               rtol=MATCH_RTOL, atol=1e-9):
                raise ConfigError(f"{head}, whose lamps differ: lamp '{name}' {key} is "
                                  f"{_show(w)} there and {_show(got[key])} in {cfg.path}; "
                                  "calibrate again for this config", file=cal.path)


def _show(v: Any) -> str:
    if isinstance(v, list | tuple):
        return "[" + ", ".join(f"{float(x):g}" for x in v) + "]"
    return f"{float(v):g}"


def apply_calibration(cfg: Config, cal: Calibration | str | Path) -> Config:
    """The calibrated config: ``cfg`` with the lamps' gains, dimmer exponents and aims and
    the ambient of ``cal`` (a Calibration or a file path) applied; refused (ConfigError)
    when ``cal`` was made for other lamps. The input config is not changed."""
    if not isinstance(cal, Calibration):
        cal = load_calibration(cal)
    check_matches(cal, cfg)
    sections = dict(cfg.sections)
    sections["calibrated_by"] = cal
    return replace(cfg, scene=calibrated_scene(cfg.scene, cal.parameters), sections=sections)


def calibration_path(cfg: Config, override: str | None = None) -> str | None:
    """The calibration to use: ``override`` (``--calibration FILE``), else the config's
    ``[calibration] file``, else None."""
    if override:
        return override
    return cfg.calibration_file


def calibrated(cfg: Config, override: str | None = None) -> Config:
    """``cfg`` with its calibration applied (``--calibration`` or ``[calibration] file``),
    or ``cfg`` itself without one."""
    path = calibration_path(cfg, override)
    return cfg if path is None else apply_calibration(cfg, path)


def add_calibration_argument(p: Any) -> None:
    """``--calibration FILE`` on a command's argparse parser."""
    p.add_argument("--calibration", metavar="FILE",
                   help="calibration JSON (rig calibrate) to apply to the config's lamps "
                   "and ambient (default: the config's [calibration] file, if any)")
