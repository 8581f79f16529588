"""Readings files (JSON): what a lux meter showed, with the rig in which state, and where.

    {"version": 1,
     "meter": {"class": "B"},
     "readings": [
       {"settings": {"lamps": {"key": {"level": 1.0}, "fill": {"level": 0.0}}},
        "lux": {"face": 812.0, "desk": 431.5}},
       {"settings": {"lamps": {"key": {"level": 0.0}, "fill": {"level": 1.0}}},
        "lux": {"face": 240.0},
        "points": [{"position": [1, 0, 0], "normal": [0, 0, 1], "lux": 95.0}]}]}

``settings`` has the schema of a settings file (rig/settings.py; lamps not named keep the
config's state); ``lux`` names config targets; ``points`` are other measured places
(``normal`` defaults to [0, 0, 1]; an optional ``name``). ``meter`` is a DIN 5032-7 class
"L", "A", "B" or "C" (total uncertainty 3 / 5 / 10 / 20 %, taken as 2σ) or
``{"uncertainty": u}`` (relative, 1σ); a reading or a point may carry its own
``"uncertainty"``. ``meter`` may add ``"systematic": s``, the relative 1σ of the meter's
calibration error, shared by all its readings (the fit's standard deviations then hold it).
Every mistake is one :class:`rig.errors.ConfigError` naming the file,
the reading and the key, before anything is used (docs/calibration.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rig.errors import ConfigError
from rig.section import Section
from rig.settings import parse_settings
from rig.userfile import load_json
from twin.calibration import Measurement, Readings
from twin.scene import Scene

#: DIN 5032-7 total uncertainty of each class (read as 2σ)
METER_CLASSES = {"L": 0.03, "A": 0.05, "B": 0.10, "C": 0.20}


@dataclass(frozen=True)
class Meter:
    """A meter: its ``label`` ("class B" or "u = 4 %") and relative 1σ ``uncertainty``."""

    label: str
    uncertainty: float
    klass: str | None = None
    systematic: float = 0.0

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"uncertainty": self.uncertainty}
        if self.klass is not None:
            out["class"] = self.klass
        if self.systematic:
            out["systematic"] = self.systematic
        return out


def meter_of_class(klass: str) -> Meter:
    """The meter of DIN 5032-7 class ``klass`` ("L", "A", "B", "C")."""
    return Meter(f"class {klass}", METER_CLASSES[klass] / 2.0, klass)


def parse_meter(s: Section, key: str = "meter") -> Meter:
    """A ``meter`` table: ``{"class": "B"}`` or ``{"uncertainty": 0.04}``."""
    t = s.table(key, where=f"{s.where + ': ' if s.where else ''}{key}")
    if t.has("class") == t.has("uncertainty"):
        raise t.error("class", "give either 'class' (L, A, B, C) or 'uncertainty' "
                      "(relative, 1 sigma), not both or neither")
    sys_ = t.number("systematic", 0.0, lo=0.0, hi=1.0)
    if t.has("class"):
        klass = t.string("class", choices=METER_CLASSES)
        t.finish(extra_allowed=("comment",))
        return replace(meter_of_class(klass), systematic=sys_)
    u = t.number("uncertainty", lo=0.0, lo_open=True, hi=1.0)
    t.finish(extra_allowed=("comment",))
    return Meter(f"u = {100 * u:g} %", u, systematic=sys_)


def load_readings(path: str | Path, scene: Scene) -> tuple[Readings, Meter]:
    """Read and validate the readings file at ``path`` against ``scene``."""
    fname = str(path)
    data = load_json(path)
    return parse_readings(data, fname, scene)


def parse_readings(data: Any, fname: str, scene: Scene) -> tuple[Readings, Meter]:
    """Validate an already-parsed readings object (see :func:`load_readings`)."""
    top = Section(data, fname, "")
    version = top.integer("version", 1, lo=1, hi=1)
    del version
    meter = parse_meter(top)
    raw = top.raw("readings")
    if not isinstance(raw, list) or not raw:
        raise top.error("readings", "must be a non-empty list of readings")
    top.finish(extra_allowed=("comment", "config", "instructions", "time_by_hand_min"))
    targets = {t.name: t for t in scene.targets}
    states, ms = [], []
    for k, item in enumerate(raw):
        s = Section(item, fname, f"reading #{k + 1}")
        states.append(_settings(s, fname, scene))
        u = s.number("uncertainty", meter.uncertainty, lo=0.0, lo_open=True, hi=1.0)
        got = s.table("lux", {}, where=f"reading #{k + 1}: lux")
        for name in got.keys():
            if name not in targets:
                raise got.error(name, "no target of this name in the config")
            t = targets[name]
            ms.append(Measurement(k, name, t.position, t.normal, _lux(got, name), u,
                                  meter.systematic, "meter"))
        for j, p in enumerate(s.tables("points", f"reading #{k + 1}: point")):
            ms.append(replace(_point(p, k, j, u), systematic=meter.systematic,
                              meter="meter"))
        if not got.keys() and not s.data.get("points"):
            raise s.error("lux", "the reading has no values (no 'lux' and no 'points')")
        s.finish(extra_allowed=("comment", "note", "title", "id"))
    return Readings(tuple(states), tuple(ms)), meter


def _settings(s: Section, fname: str, scene: Scene) -> dict:
    raw = s.raw("settings", {"lamps": {}})
    try:
        return parse_settings(raw, fname, scene)
    except ConfigError as exc:
        where = s.where + ": settings" + (f": {exc.where}" if exc.where else "")
        raise ConfigError(exc.reason, file=fname, where=where, key=exc.key) from None


def _lux(s: Section, key: str) -> float:
    v = s.raw(key)
    if v is None:
        raise s.error(key, "has no value yet: fill in what the meter showed [lx]")
    return s.check_number(key, v, lo=0.0)


def _point(p: Section, k: int, j: int, u: float) -> Measurement:
    pos = p.vector("position")
    nrm = p.vector("normal", (0.0, 0.0, 1.0), nonzero=True)
    name = p.string("name", f"point {j + 1}")
    lux = _lux(p, "lux")
    uu = p.number("uncertainty", u, lo=0.0, lo_open=True, hi=1.0)
    p.finish(extra_allowed=("comment",))
    return Measurement(k, name, pos, nrm, lux, uu)
