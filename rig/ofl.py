"""Open Fixture Library profiles (JSON, schema 12.x): the channel layout of one fixture mode.

A profile names its channels in ``availableChannels`` (and ``templateChannels`` expanded over
the ``matrix`` pixel keys and groups); each channel has a ``capability`` (or ``capabilities``
by DMX range), optional ``fineChannelAliases`` (the fine bytes of a 16- or 24-bit channel,
coarse first) and a ``defaultValue``. A mode lists the channels in DMX order (``null`` is an
unused slot). :func:`load_profile` reads and checks a file; :meth:`Profile.layout` gives one
mode's :class:`Slot` list.

What the twin models (``MODELED``): ``Intensity`` → the lamp's level; ``Zoom`` with numeric
angles → ``cone_deg`` (OFL angles are full beam angles: a 25° zoom is ``cone_deg = 12.5``);
``Pan`` / ``Tilt`` with numeric angles → the aim about the yoke (:mod:`twin.yoke`);
``ColorIntensity`` of Red, Green, Blue or White → the lamp's ``color``. Everything else
(strobe, colour temperature, presets, speeds, maintenance) is held at the profile's default.

Every error is one line naming the file, the channel or mode and the key.

Notes
-----
OFL defines ``defaultValue`` and ``dmxRange`` in the channel's ``dmxValueResolution``
(default: the finest its aliases give, 8 bits per byte). A mode that uses only the coarse
byte of a 16-bit channel takes the top byte (value >> 8). Reference: the OFL fixture format,
https://github.com/OpenLightingProject/open-fixture-library/blob/master/docs/fixture-format.md
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rig.errors import ConfigError

#: capability types the twin models, and what they drive
MODELED = {"Intensity": "level", "Zoom": "cone_deg", "Pan": "pan_deg", "Tilt": "tilt_deg",
           "ColorIntensity": "color"}
#: emitter colours the twin models, in the twin's linear RGB
EMITTERS = {"Red": (1.0, 0.0, 0.0), "Green": (0.0, 1.0, 0.0), "Blue": (0.0, 0.0, 1.0),
            "White": (1.0, 1.0, 1.0)}
_ANGLE = re.compile(r"^(-?\d+(?:\.\d+)?)deg$")
_PERCENT = re.compile(r"^(-?\d+(?:\.\d+)?)%$")


@dataclass(frozen=True)
class Channel:
    """One OFL channel: ``kind`` (a MODELED key or the OFL capability type, "" = none),
    ``color`` (ColorIntensity), ``angles`` (start, end) [°] of Zoom/Pan/Tilt, ``dmx_range``
    (lo, hi) of the modelled capability in ``bits`` resolution, ``default`` in ``bits``."""

    name: str
    kind: str
    bits: int
    default: int
    fine: tuple[str, ...] = ()
    color: str | None = None
    angles: tuple[float, float] | None = None
    dmx_range: tuple[int, int] | None = None
    ignored_why: str | None = None  # a modelled type the twin still cannot use, and why

    @property
    def modeled(self) -> bool:
        return self.kind in MODELED and self.ignored_why is None


@dataclass(frozen=True)
class Slot:
    """One parameter of a mode: the ``channel``, its first DMX ``offset`` (0-based from the
    start address), ``width`` 1..3 bytes (coarse first), and its ``default`` at that width."""

    channel: Channel
    offset: int
    width: int
    default: int

    @property
    def full(self) -> int:
        return (1 << (8 * self.width)) - 1

    def range(self) -> tuple[int, int]:
        """The modelled capability's DMX range at this slot's width."""
        lo, hi = self.channel.dmx_range or (0, (1 << self.channel.bits) - 1)
        shift = self.channel.bits - 8 * self.width
        return (lo >> shift, hi >> shift) if shift >= 0 else (lo << -shift, hi << -shift)


@dataclass(frozen=True)
class Profile:
    """A fixture profile: ``name``, ``file``, ``channels`` by name (fine aliases included,
    pointing at their coarse channel), ``modes`` (name → channel names, None = unused),
    ``lens_deg`` physical.lens.degreesMinMax [°] (full angles), ``lumens`` physical.bulb."""

    name: str
    file: str
    channels: dict[str, Channel]
    modes: dict[str, list[str | None]]
    lens_deg: tuple[float, float] | None = None
    lumens: float | None = None
    fine_of: dict[str, tuple[str, int]] = field(default_factory=dict)

    def layout(self, mode: str) -> list[Slot]:
        """The parameters of ``mode`` in DMX order; a fine channel used without its coarse
        one, or a coarse one listed twice, is an error."""
        if mode not in self.modes:
            raise ConfigError(f"has no mode '{mode}' (modes: {', '.join(self.modes)})",
                              file=self.file, key="mode")
        names = self.modes[mode]
        slots: list[Slot] = []
        for off, nm in enumerate(names):
            if nm is None or nm in self.fine_of:
                continue
            ch = self.channels[nm]
            width = 1
            for k, fn in enumerate(ch.fine, start=1):
                if fn in names:
                    if names.index(fn) != off + k:
                        raise ConfigError(f"fine channel '{fn}' does not follow '{nm}'",
                                          file=self.file, where=f"mode '{mode}'")
                    width = k + 1
            shift = ch.bits - 8 * width
            dflt = ch.default >> shift if shift >= 0 else ch.default << -shift
            slots.append(Slot(channel=ch, offset=off, width=width, default=dflt))
        for nm in names:
            if nm in self.fine_of and self.fine_of[nm][0] not in names:
                raise ConfigError(f"uses fine channel '{nm}' without its coarse channel",
                                  file=self.file, where=f"mode '{mode}'")
        return slots

    def footprint(self, mode: str) -> int:
        """DMX channels of ``mode``."""
        return len(self.modes[mode])


def _err(file: str, where: str | None, key: str | None, msg: str) -> ConfigError:
    return ConfigError(msg, file=file, where=where, key=key)


def _angle(v: Any) -> float | None:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    m = _ANGLE.match(v) if isinstance(v, str) else None
    return float(m.group(1)) if m else None


def _value(v: Any, bits: int, file: str, where: str, key: str) -> int:
    full = (1 << bits) - 1
    if isinstance(v, str) and _PERCENT.match(v):
        return round(float(_PERCENT.match(v).group(1)) / 100.0 * full)
    if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= full:
        raise _err(file, where, key, f"must be an integer 0..{full} or a percentage, "
                   f"got {v!r}")
    return v


def _channel(name: str, d: Any, file: str) -> Channel:
    where = f"channel '{name}'"
    if not isinstance(d, dict):
        raise _err(file, where, None, "must be an object")
    fine = d.get("fineChannelAliases", [])
    if not isinstance(fine, list) or not all(isinstance(f, str) for f in fine):
        raise _err(file, where, "fineChannelAliases", "must be a list of channel names")
    bits = 8 * (1 + len(fine))
    res = d.get("dmxValueResolution")
    if res is not None:
        if res not in ("8bit", "16bit", "24bit"):
            raise _err(file, where, "dmxValueResolution", f"must be 8bit, 16bit or 24bit, "
                       f"got {res!r}")
        bits = int(res[:-3])
    default = _value(d.get("defaultValue", 0), bits, file, where, "defaultValue")
    caps = [d["capability"]] if "capability" in d else d.get("capabilities")
    if not isinstance(caps, list) or not caps or not all(isinstance(c, dict) for c in caps):
        raise _err(file, where, "capability", "needs a 'capability' object or a "
                   "'capabilities' list")
    full = (1 << bits) - 1
    for c in caps:
        if "type" not in c:
            raise _err(file, where, "capability", "a capability has no 'type'")
    modelled = [c for c in caps if c["type"] in MODELED]
    cap = modelled[0] if modelled else caps[0]
    kind = cap["type"] if modelled else "/".join(dict.fromkeys(c["type"] for c in caps))
    rng = cap.get("dmxRange", [0, full])
    if not (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, int) for x in rng)
            and 0 <= rng[0] <= rng[1] <= full):
        raise _err(file, where, "dmxRange", f"must be [lo, hi] inside 0..{full}, got {rng!r}")
    angles, color, why = None, None, None
    if kind in ("Zoom", "Pan", "Tilt"):
        a, b = _angle(cap.get("angleStart", cap.get("angle"))), _angle(
            cap.get("angleEnd", cap.get("angle")))
        if a is None or b is None or a == b:
            why = (f"its angles ({cap.get('angleStart', cap.get('angle'))!r}.."
                   f"{cap.get('angleEnd')!r}) are not a numeric range in degrees")
        else:
            angles = (a, b)
    if kind == "ColorIntensity":
        color = cap.get("color")
        if color not in EMITTERS:
            why = f"colour {color!r} is not one the twin mixes ({', '.join(EMITTERS)})"
    if len(modelled) > 1 and why is None:
        why = "it has several modelled capabilities by DMX range"
    return Channel(name=name, kind=kind, bits=bits, default=default, fine=tuple(fine),
                   color=color, angles=angles, dmx_range=(rng[0], rng[1]), ignored_why=why)


def _templates(data: dict, file: str) -> dict[str, Any]:
    """``templateChannels`` expanded over every pixel key and pixel group name."""
    tpl = data.get("templateChannels", {})
    if not tpl:
        return {}
    mx = data.get("matrix", {})
    keys: list[str] = []
    for plane in mx.get("pixelKeys", []):
        for row in plane:
            keys += [k for k in row if isinstance(k, str) and k not in keys]
    keys += list(mx.get("pixelGroups", {}))
    out: dict[str, Any] = {}
    for name, d in tpl.items():
        if "$pixelKey" not in name:
            raise _err(file, f"template channel '{name}'", None, "has no $pixelKey")
        for k in keys:
            c = json.loads(json.dumps(d).replace("$pixelKey", k))
            out[name.replace("$pixelKey", k)] = c
    return out


def _mode_channels(mode: dict, data: dict, file: str) -> list[str | None]:
    where = f"mode '{mode.get('name')}'"
    out: list[str | None] = []
    for entry in mode.get("channels", []):
        if entry is None or isinstance(entry, str):
            out.append(entry)
        elif isinstance(entry, dict) and entry.get("insert") == "matrixChannels":
            groups = data.get("matrix", {}).get("pixelGroups", {})
            rep = entry.get("repeatFor")
            pixels = [p for g in rep for p in groups.get(g, [g])] \
                if isinstance(rep, list) else None
            if pixels is None:
                raise _err(file, where, "repeatFor", f"must be a list of pixel keys or "
                           f"groups, got {rep!r}")
            tpl = entry.get("templateChannels", [])
            if entry.get("channelOrder") == "perChannel":
                out += [t.replace("$pixelKey", p) for t in tpl for p in pixels]
            else:
                out += [t.replace("$pixelKey", p) for p in pixels for t in tpl]
        else:
            raise _err(file, where, "channels", f"cannot read the entry {entry!r}")
    return out


def load_profile(path: str | Path) -> Profile:
    """Read and check the OFL profile at ``path``; ConfigError (one line) when it is bad."""
    file = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise _err(file, None, None, f"cannot read the fixture profile: "
                   f"{exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise _err(file, None, None, f"is not JSON: {exc.msg} at line {exc.lineno}") from None
    if not isinstance(data, dict) or not isinstance(data.get("availableChannels"), dict):
        raise _err(file, None, "availableChannels", "is not an OFL fixture profile "
                   "(no 'availableChannels' object)")
    raw = {**data["availableChannels"], **_templates(data, file)}
    channels: dict[str, Channel] = {}
    fine_of: dict[str, tuple[str, int]] = {}
    for name, d in raw.items():
        ch = _channel(name, d, file)
        channels[name] = ch
        for k, fn in enumerate(ch.fine, start=1):
            fine_of[fn] = (name, k)
    modes: dict[str, list[str | None]] = {}
    if not isinstance(data.get("modes"), list) or not data["modes"]:
        raise _err(file, None, "modes", "needs a non-empty list of modes")
    for m in data["modes"]:
        if not isinstance(m, dict) or not isinstance(m.get("name"), str):
            raise _err(file, None, "modes", "every mode needs a 'name'")
        names = _mode_channels(m, data, file)
        for nm in names:
            if nm is not None and nm not in channels and nm not in fine_of:
                raise _err(file, f"mode '{m['name']}'", "channels",
                           f"names the unknown channel '{nm}'")
        if len(names) > 512:
            raise _err(file, f"mode '{m['name']}'", "channels", f"has {len(names)} "
                       "channels, more than a DMX universe (512)")
        modes[m["name"]] = names
    phys = data.get("physical", {}) if isinstance(data.get("physical"), dict) else {}
    lens = phys.get("lens", {}).get("degreesMinMax") if isinstance(phys.get("lens"),
                                                                    dict) else None
    bulb = phys.get("bulb", {}) if isinstance(phys.get("bulb"), dict) else {}
    lumens = bulb.get("lumens")
    return Profile(name=str(data.get("name", Path(path).stem)), file=file, channels=channels,
                   modes=modes, lens_deg=tuple(map(float, lens)) if lens else None,
                   lumens=float(lumens) if isinstance(lumens, (int, float)) else None,
                   fine_of=fine_of)


def describe(profile: Profile) -> dict[str, Any]:
    """What the twin models of ``profile`` and what it ignores, per channel (for `rig
    fixtures import`): {"name", "modes": {mode: footprint}, "modeled": [..], "ignored": [..],
    "lens_deg", "lumens"}."""
    groups: dict[tuple[bool, str], list[str]] = {}
    used = {nm for names in profile.modes.values() for nm in names if nm}
    for name, ch in profile.channels.items():
        if name not in used and not any(f in used for f in ch.fine):
            continue
        if ch.modeled:
            extra = (f" {ch.angles[0]:g}..{ch.angles[1]:g}°" if ch.angles else "") + (
                f" {ch.color}" if ch.color else "")
            if ch.kind == "Zoom" and ch.angles:  # OFL's full beam angles; cone_deg is half
                extra = (f" {ch.angles[0] / 2:g}..{ch.angles[1] / 2:g}° (zoom "
                         f"{ch.angles[0]:g}..{ch.angles[1]:g}° full angle)")
            what = f"{ch.kind} → {MODELED[ch.kind]}{extra}, {ch.bits}-bit"
        else:
            what = f"{ch.kind}: " + (ch.ignored_why or f"held at its default {ch.default}")
        groups.setdefault((ch.modeled, what), []).append(name)
    modeled, ignored = [], []
    for (is_mod, what), names in groups.items():
        shown = ", ".join(names) if len(names) <= 3 else \
            f"{names[0]}, {names[1]}, … {names[-1]} ({len(names)} channels)"
        (modeled if is_mod else ignored).append(f"{shown} ({what})")
    return {"name": profile.name, "file": profile.file,
            "modes": {m: len(v) for m, v in profile.modes.items()},
            "modeled": modeled, "ignored": ignored, "lens_deg": profile.lens_deg,
            "lumens": profile.lumens}
