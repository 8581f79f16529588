"""Settings files (JSON): per lamp what the rig can change — level, cone_deg, flaps, doors_deg.

    {"lamps": {"key": {"level": 0.8, "cone_deg": 20,
                       "doors_deg": {"x_min": -25, "x_max": 30},
                       "flaps": {"y_max": 1.5}}}}

Angles in degrees, flap limits in metres. A partial flaps/doors table changes only the
limits it names. This is what `rig plan --out` writes and `rig predict --settings` and
`rig apply` read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from rig.config import DOOR_KEYS, FLAP_KEYS, check_known, check_ordered, parse_cone
from rig.errors import ConfigError
from rig.section import Section
from rig.userfile import load_json
from twin.scene import Doors, Flaps, Lamp, LampSetting, Scene

#: the settings file format this code reads and writes ("version" in the file; optional)
SETTINGS_VERSION = 1

SETTING_KEYS = ("level", "cone_deg", "flaps", "doors_deg")


class Settings(Mapping[str, LampSetting]):
    """Per lamp what the rig can change, lamp name → :class:`twin.scene.LampSetting`
    (level [1], cone [rad], flaps [m], doors [rad]; None leaves a field as it is): a plan's
    answer or a settings file's content. ``scene.with_settings(s)`` applies it."""

    def __init__(self, lamps: Mapping[str, LampSetting] | None = None) -> None:
        self._lamps = dict(lamps or {})

    def __getitem__(self, name: str) -> LampSetting:
        return self._lamps[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._lamps)

    def __len__(self) -> int:
        return len(self._lamps)

    def __repr__(self) -> str:
        return f"Settings({self._lamps!r})"

    def as_dict(self) -> dict[str, Any]:
        """The settings file's JSON object (degrees, metres)."""
        return settings_to_json(self)

    def save(self, path: str | Path) -> None:
        """Write the settings file (what `rig plan --out` writes) to ``path``."""
        try:
            Path(path).write_text(json.dumps(self.as_dict(), indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot write settings: {exc.strerror or exc}",
                              file=str(path)) from None

    @classmethod
    def load(cls, path: str | Path, scene: Scene) -> Settings:
        """Read and validate the settings file at ``path`` against the lamps of ``scene``."""
        return load_settings(path, scene)


def load_settings(path: str | Path, scene: Scene) -> Settings:
    """Read and validate a settings file against the lamps of ``scene`` (read by
    :func:`rig.userfile.load_json`, the same checked path as a config)."""
    return parse_settings(load_json(path), str(path), scene)


def parse_settings(data: Any, fname: str, scene: Scene) -> Settings:
    top = Section(data, fname, "")
    if top.has("version") and top.integer("version") != SETTINGS_VERSION:
        raise top.error("version", f"this lamprig reads settings files of version "
                        f"{SETTINGS_VERSION}, got {top.raw('version')}")
    lamps = top.table("lamps", where="lamps")
    top.finish(extra_allowed=("version", "comment"))
    by_name = {lp.name: lp for lp in scene.lamps}
    out: dict[str, LampSetting] = {}
    for name in lamps.keys():
        lamps.raw(name)
        if name not in by_name:
            raise ConfigError("no lamp of this name in the config", file=fname,
                              where=f"lamp '{name}'")
        s = lamps.table(name, where=f"lamp '{name}'")
        out[name] = parse_lamp_setting(s, by_name[name])
    return Settings(out)


def parse_lamp_setting(s: Section, lamp: Lamp) -> LampSetting:
    level = s.number("level", None, lo=0.0, hi=1.0)
    cone = None
    if s.has("cone_deg"):
        soft = math.degrees(lamp.cone_soft)
        cone, _ = parse_cone(s, s.raw("cone_deg"), soft)
    flaps = doors = None
    if s.has("flaps"):
        t = s.table("flaps")
        check_known(s, "flaps", t, FLAP_KEYS)
        vals = {k: s.check_number(f"flaps.{k}", t.raw(k), allow_inf=True)
                for k in FLAP_KEYS if t.has(k)}
        base = lamp.flaps or Flaps()
        check_ordered(s, "flaps", {**dict(zip(FLAP_KEYS, base.limits(), strict=True)), **vals},
                 ("x", "y", "z"))
        flaps = replace(base, **vals)
    if s.has("doors_deg"):
        t = s.table("doors_deg")
        check_known(s, "doors_deg", t, DOOR_KEYS)
        vals = {k: s.check_number(f"doors_deg.{k}", t.raw(k), lo=-180.0, hi=180.0)
                for k in DOOR_KEYS if t.has(k)}
        base = lamp.doors or Doors()
        merged = {**{k: math.degrees(v) for k, v in zip(DOOR_KEYS, base.limits(), strict=True)},
                  **vals}
        check_ordered(s, "doors_deg", merged, ("x", "y"))
        doors = replace(base, **{k: math.radians(v) for k, v in vals.items()})
    aim = s.vector("aim", None, nonzero=True)  # a moving light's beam direction
    if aim is not None:
        n = math.sqrt(sum(a * a for a in aim))
        aim = tuple(a / n for a in aim)
    s.finish()
    return LampSetting(level=level, cone=cone, flaps=flaps, doors=doors, aim=aim)


def settings_to_json(settings: Mapping[str, LampSetting]) -> dict[str, Any]:
    """The JSON object of a settings file (degrees, metres; infinite flap limits left out)."""
    lamps: dict[str, Any] = {}
    for name, st in settings.items():
        d: dict[str, Any] = {}
        if st.level is not None:
            d["level"] = st.level
        if st.cone is not None:
            d["cone_deg"] = math.degrees(st.cone)
        if st.flaps is not None:
            d["flaps"] = {k: v for k, v in zip(FLAP_KEYS, st.flaps.limits(), strict=True)
                          if math.isfinite(v)}
        if st.doors is not None:
            d["doors_deg"] = {k: math.degrees(v)
                              for k, v in zip(DOOR_KEYS, st.doors.limits(), strict=True)
                              if abs(v) < math.pi}
        if st.aim is not None:
            d["aim"] = [float(a) for a in st.aim]
        lamps[name] = d
    return {"version": SETTINGS_VERSION, "lamps": lamps}
