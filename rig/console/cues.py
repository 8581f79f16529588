"""Cues: recorded states with a fade time, kept in a cue file next to the config.

The cue file (``CONFIG`` with ``.cues.json`` for ``.toml``, or ``rig serve --cues FILE``) is
JSON; each cue's ``lamps`` is a settings file's ``lamps`` object (rig/settings.py):

    {"version": 1,
     "cues": [{"id": "1", "name": "interview", "fade_s": 2.0,
               "lamps": {"key": {"level": 0.8, "cone_deg": 25.0,
                                 "doors_deg": {"x_min": -20, "x_max": 20,
                                               "y_min": -18, "y_max": 15}},
                         "fill": {"level": 0.6}}}]}

``id`` a short string (digits and dots sort as numbers: "1" < "1.5" < "2"); ``fade_s`` [s]
0..3600; a lamp a cue does not name keeps its fader when the cue runs. Read through the
same checked path as a settings file: a mistake is one line naming the file, the cue and
the key. Written atomically (a temporary file renamed over it) on every change.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rig.errors import ConfigError
from rig.section import Section
from rig.settings import parse_settings, settings_to_json
from rig.userfile import load_json
from twin.scene import LampSetting, Scene

MAX_FADE_S = 3600.0
ID_RE = re.compile(r"^[A-Za-z0-9._-]{1,32}$")


@dataclass
class Cue:
    """One cue: ``id``, ``name``, ``fade_s`` [s], ``lamps`` (lamp → LampSetting)."""

    id: str
    name: str = ""
    fade_s: float = 0.0
    lamps: dict[str, LampSetting] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "fade_s": self.fade_s,
                "lamps": settings_to_json(self.lamps)["lamps"]}


def default_cue_file(config_path: str) -> Path:
    """The cue file next to a config: ``studio.toml`` → ``studio.cues.json``."""
    p = Path(config_path)
    return p.with_name(p.stem + ".cues.json")


def sort_key(cue_id: str) -> tuple:
    """Ids of digits and dots sort as numbers, then the others by name."""
    try:
        return (0, float(cue_id), cue_id)
    except ValueError:
        return (1, 0.0, cue_id)


def check_id(cue_id: Any, where: str) -> str:
    if not isinstance(cue_id, str) or not ID_RE.match(cue_id):
        raise ConfigError(f"must be 1..32 letters, digits, '.', '_' or '-', got {cue_id!r}",
                          file=where, key="id")
    return cue_id


def check_fade(fade: Any, where: str) -> float:
    if isinstance(fade, bool) or not isinstance(fade, int | float) or \
            not math.isfinite(fade) or not 0.0 <= fade <= MAX_FADE_S:
        raise ConfigError(f"must be a time in 0..{MAX_FADE_S:g} s, got {fade!r}", file=where,
                          key="fade_s")
    return float(fade)


def check_name(name: Any, where: str) -> str:
    if not isinstance(name, str) or len(name) > 200:
        raise ConfigError(f"must be a text of at most 200 characters, got {name!r}",
                          file=where, key="name")
    return name


def parse_cue(d: Any, where: str, scene: Scene) -> Cue:
    """One cue object (see the module) read against the lamps of ``scene``."""
    if not isinstance(d, dict):
        raise ConfigError("must be a JSON object with id, name, fade_s, lamps", file=where)
    s = Section(d, where, "cue")
    cue_id = check_id(d.get("id"), where)
    s.where = f"cue '{cue_id}'"
    unknown = sorted(set(d) - {"id", "name", "fade_s", "lamps"})
    if unknown:
        raise ConfigError("unknown key (known: id, name, fade_s, lamps)", file=where,
                          where=s.where, key=unknown[0])
    lamps = parse_settings({"lamps": d.get("lamps", {})}, f"{where}: cue '{cue_id}'", scene)
    return Cue(id=cue_id, name=check_name(d.get("name", ""), where),
               fade_s=check_fade(d.get("fade_s", 0.0), where), lamps=dict(lamps))


class CueStore:
    """The cues of a cue file, in id order; every change is written at once."""

    def __init__(self, path: Path, scene: Scene) -> None:
        self.path, self.scene = Path(path), scene
        self.cues: dict[str, Cue] = {}
        if self.path.exists():
            self.cues = self.read()

    def read(self) -> dict[str, Cue]:
        data = load_json(self.path)
        f = str(self.path)
        if not isinstance(data, dict) or not isinstance(data.get("cues", []), list):
            raise ConfigError("must be a JSON object {\"version\": 1, \"cues\": [...]}", file=f)
        extra = sorted(set(data) - {"version", "cues", "comment"})
        if extra:
            raise ConfigError("unknown key (known: version, cues, comment)", file=f,
                              key=extra[0])
        version = data.get("version", 1)
        if version != 1 or isinstance(version, bool):  # rewritten as version 1 on a change
            raise ConfigError(f"this lamprig reads cue files of version 1, got {version!r}",
                              file=f, key="version")
        out: dict[str, Cue] = {}
        for k, d in enumerate(data.get("cues", [])):
            cue = parse_cue(d, f"{f}: cues[{k}]" if not isinstance(d, dict) else f, self.scene)
            if cue.id in out:
                raise ConfigError("is there twice", file=f, where=f"cue '{cue.id}'", key="id")
            out[cue.id] = cue
        return dict(sorted(out.items(), key=lambda kv: sort_key(kv[0])))

    def ordered(self) -> list[Cue]:
        return list(self.cues.values())

    def put(self, cue: Cue) -> Cue:
        self.cues[cue.id] = cue
        self.cues = dict(sorted(self.cues.items(), key=lambda kv: sort_key(kv[0])))
        self.save()
        return cue

    def delete(self, cue_id: str) -> None:
        del self.cues[cue_id]
        self.save()

    def next_id(self) -> str:
        """One more than the highest whole-number id."""
        nums = [float(c) for c in self.cues if sort_key(c)[0] == 0]
        return str(int(math.floor(max(nums))) + 1 if nums else 1)

    def after(self, cue_id: str | None, step: int) -> Cue | None:
        """The cue ``step`` (+1 next, -1 previous) from ``cue_id`` in the list."""
        ids = list(self.cues)
        if not ids:
            return None
        if cue_id not in self.cues:
            return self.cues[ids[0]] if step > 0 else None
        k = ids.index(cue_id) + step
        return self.cues[ids[k]] if 0 <= k < len(ids) else None

    def save(self) -> None:
        data = {"version": 1, "cues": [c.as_dict() for c in self.cues.values()]}
        text = json.dumps(data, indent=2) + "\n"
        try:
            fd, tmp = tempfile.mkstemp(prefix=self.path.name, dir=self.path.parent)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, self.path)
        except OSError as exc:
            raise ConfigError(f"cannot write the cue file: {exc.strerror or exc}",
                              file=str(self.path)) from None
