"""A DMX lamp patched with an Open Fixture Library profile: twin state ↔ DMX slot values.

:class:`FixtureMap` maps one lamp's twin state to the values of its profile mode's slots
(:mod:`rig.ofl`), and back:

- Intensity: value = lo + round(level · (hi − lo)) over the capability's DMX range (the
  Enttec backend's level map, at the slot's 8/16/24-bit width);
- Zoom: the full beam angle 2·cone_deg [°] linear between the capability's angleStart (at
  lo) and angleEnd (at hi); a lamp with no cone gets the widest angle;
- Pan, Tilt: the lamp's aim as yoke angles (:func:`twin.yoke.angles`, nearest to the home
  pose), linear over angleStart..angleEnd; an aim the yoke cannot reach is refused;
- ColorIntensity: the lamp's colour c split over the emitters (Red, Green, Blue and White):
  with a White emitter w = min(c)/max(c) and each of R, G, B = c_i/max(c) − w, without
  one R, G, B = c_i/max(c); every slot of a colour gets the same value;
- every other slot is held at the profile's ``defaultValue``.

A ``park`` (a lamp's slots held by the patch) merges with the cue as issue 16 has it
(``park_mode = "merge"``, the default): an intensity slot takes the higher of the park's and
the cue's values (highest-takes-precedence), every other slot latest-takes-precedence with
the park the earlier source: the cue's value where the cue sets that slot's field (level,
cone, aim), the park's elsewhere (the configured state is earlier still). With
``park_mode = "hold"`` the parked slots hold their values whatever the cues do, as a
console's park does (ETC Eos: "prohibiting manual control override, cue or submaster
playback modification"). Two cues applied together merge before they reach here
(:func:`rig.apply_cues.merge_cues`: level highest-takes-precedence, the rest latest-takes-
precedence). A blackout zeroes intensity slots only, parked ones included (:func:`blackout`).

The motors' ``slew`` rates (:class:`rig.fixture_motion.Slew`) give the travel time of a
move (:meth:`FixtureMap.travel_time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rig.errors import ConfigError
from rig.fixture_motion import DEFAULT, Slew, travel_time
from rig.ofl import EMITTERS, Profile, Slot
from twin import yoke as yk
from twin.scene import Lamp

TOL = 1e-9
PARK_MODES = ("merge", "hold")
FIELD = {"Intensity": "level", "Zoom": "cone", "Pan": "aim", "Tilt": "aim",
         "ColorIntensity": "color"}  # the twin field a modelled slot's kind carries


@dataclass(frozen=True)
class FixtureMap:
    """One lamp's slots: ``slots`` of ``mode`` in ``profile`` (only ``part`` when given),
    ``yoke`` of a moving light, ``park`` slot values by channel name and how they meet a
    cue (``park_mode``: "merge" HTP/LTP, "hold"), the motors' ``slew``."""

    profile: Profile
    mode: str
    slots: tuple[Slot, ...]
    yoke: yk.Yoke | None = None
    park: dict[str, int] = field(default_factory=dict)
    slew: Slew = DEFAULT
    park_mode: str = "merge"

    @property
    def first(self) -> int:
        """Offset of the lamp's first slot from the fixture's start address."""
        return min(s.offset for s in self.slots)

    @property
    def span(self) -> int:
        """DMX channels from the first slot to the end of the last."""
        return max(s.offset + s.width for s in self.slots) - self.first

    def by_kind(self, kind: str) -> list[Slot]:
        return [s for s in self.slots if s.channel.modeled and s.channel.kind == kind]

    @property
    def drives(self) -> set[str]:
        """Twin fields this fixture drives: level, cone, aim, color."""
        k = {s.channel.kind for s in self.slots if s.channel.modeled}
        return ({"level"} if "Intensity" in k else set()) | (
            {"cone"} if "Zoom" in k else set()) | (
            {"aim"} if {"Pan", "Tilt"} <= k and self.yoke else set()) | (
            {"color"} if "ColorIntensity" in k else set())

    def held(self) -> list[str]:
        """Slots held at the profile's defaults (nothing in the twin drives them)."""
        return [f"{s.channel.name} = {self.park.get(s.channel.name, s.default)}"
                for s in self.slots if not s.channel.modeled or
                (s.channel.kind in ("Pan", "Tilt") and self.yoke is None)]

    def zoom_range(self) -> tuple[float, float] | None:
        """The cone half-angle range [°] of the zoom slot, narrow first."""
        z = self.by_kind("Zoom")
        if not z:
            return None
        a, b = z[0].channel.angles
        return (min(a, b) / 2.0, max(a, b) / 2.0)

    # -- twin → DMX ---------------------------------------------------------------------
    def encode(self, lamp: Lamp, limit: Any, sets: frozenset[str] = frozenset()
               ) -> dict[str, int]:
        """Slot values (by channel name) for ``lamp`` with the park over them; ``sets``: the
        twin fields (level, cone, aim) a cue sets (:meth:`with_park`); ``limit(key, msg)``
        makes the error for a value outside the fixture's range."""
        out: dict[str, int] = {}
        pan_tilt = self._pan_tilt(lamp, limit)
        mix = _mix(lamp.color, {s.channel.color for s in self.by_kind("ColorIntensity")})
        for s in self.slots:
            ch, (lo, hi) = s.channel, s.range()
            if not ch.modeled:
                out[ch.name] = s.default
            elif ch.kind == "Intensity":
                out[ch.name] = lo + round(min(max(lamp.level, 0.0), 1.0) * (hi - lo))
            elif ch.kind == "ColorIntensity":
                out[ch.name] = lo + round(mix[ch.color] * (hi - lo))
            elif ch.kind == "Zoom":
                full = 2.0 * (math.degrees(lamp.cone) if lamp.cone is not None
                              else max(ch.angles))
                out[ch.name] = _linear(full, ch.angles, lo, hi, "cone_deg", limit, 0.5)
            elif pan_tilt is None:
                out[ch.name] = s.default
            else:
                deg = math.degrees(pan_tilt[0 if ch.kind == "Pan" else 1])
                out[ch.name] = _linear(deg, ch.angles, lo, hi, "aim", limit, 1.0)
        return self.with_park(out, sets)

    def with_park(self, out: dict[str, int], sets: frozenset[str]) -> dict[str, int]:
        """Slot values ``out`` of a lamp state under the park. "hold": every parked slot at
        the park's value. "merge": a parked intensity slot the higher of the two (HTP); any
        other parked slot the cue's value where a cue sets its field (``sets``: level,
        cone, aim, and only fields this fixture drives), else the park's (LTP, the park
        being the earlier source)."""
        if self.park_mode == "hold":
            return {**out, **self.park}
        kinds = {s.channel.name: s.channel for s in self.slots}
        cue = sets & self.drives
        merged = dict(out)
        for name, v in self.park.items():
            ch = kinds[name]
            if ch.kind == "Intensity":
                merged[name] = max(out[name], v)
            elif not (ch.modeled and FIELD.get(ch.kind) in cue):
                merged[name] = v
        return merged

    def _pan_tilt(self, lamp: Lamp, limit: Any) -> tuple[float, float] | None:
        if self.yoke is None or not self.by_kind("Pan") or not self.by_kind("Tilt"):
            return None
        pt = yk.angles(self.yoke, lamp.aim)
        if pt is None:
            raise limit("aim", f"aim {tuple(round(a, 4) for a in lamp.aim)} is outside the "
                        "yoke's reach (pan "
                        + "..".join(f"{math.degrees(a):g}" for a in self.yoke.pan_range)
                        + "°, tilt "
                        + "..".join(f"{math.degrees(a):g}" for a in self.yoke.tilt_range)
                        + "°)")
        return pt

    def intensity_names(self) -> set[str]:
        return {s.channel.name for s in self.slots if s.channel.kind == "Intensity"}

    def motor_span(self) -> dict[str, float]:
        """The whole travel of each motor axis [°]: pan_deg, tilt_deg, cone_deg."""
        out = {}
        for kind, key in (("Pan", "pan_deg"), ("Tilt", "tilt_deg"), ("Zoom", "cone_deg")):
            z = self.by_kind(kind)
            if z and (kind == "Zoom" or self.yoke is not None):
                a, b = z[0].channel.angles
                out[key] = abs(b - a) / (2.0 if kind == "Zoom" else 1.0)
        return out

    def travel_time(self, start: dict[str, int] | None, end: dict[str, int]) -> float:
        """Estimated time [s] the motors need from slot values ``start`` (None: unknown,
        the whole travel) to ``end``, at the ``slew`` rates."""
        a = None if start is None else self.decode(start)
        b = {k: v for k, v in self.decode(end).items() if k in self.motor_span()}
        return travel_time(self.slew, self.zoom_range(), a, b, self.motor_span())

    def at_angles(self, values: dict[str, int], angles: dict[str, float]) -> dict[str, int]:
        """``values`` with the Pan, Tilt and Zoom slots at ``angles`` (pan_deg, tilt_deg,
        cone_deg [°]): the slots of where a simulated fixture's motors are."""
        out = dict(values)
        for s in self.slots:
            ch, key = s.channel, {"Pan": "pan_deg", "Tilt": "tilt_deg",
                                  "Zoom": "cone_deg"}.get(s.channel.kind)
            if ch.modeled and key in angles:
                lo, hi = s.range()
                a, b = ch.angles
                x = angles[key] * (2.0 if ch.kind == "Zoom" else 1.0)
                out[ch.name] = lo + round(min(max((x - a) / (b - a), 0.0), 1.0) * (hi - lo))
        return out

    def data(self, values: dict[str, int]) -> bytes:
        """The bytes of the lamp's span (coarse byte first; unused slots 0)."""
        out = bytearray(self.span)
        for s in self.slots:
            v = values.get(s.channel.name, s.default)
            out[s.offset - self.first:s.offset - self.first + s.width] = v.to_bytes(
                s.width, "big")
        return bytes(out)

    def values(self, data: bytes) -> dict[str, int]:
        """Slot values read from the span's bytes (the inverse of :meth:`data`)."""
        return {s.channel.name: int.from_bytes(
            data[s.offset - self.first:s.offset - self.first + s.width], "big")
            for s in self.slots}

    # -- DMX → twin ---------------------------------------------------------------------
    def decode(self, values: dict[str, int]) -> dict[str, Any]:
        """Twin units of slot values: level [1], cone_deg [°] (half-angle), pan_deg,
        tilt_deg [°], aim (unit vector, after the yoke), color (emitter mix)."""
        out: dict[str, Any] = {}
        for s in self.slots:
            ch, (lo, hi) = s.channel, s.range()
            if not ch.modeled or ch.name not in values:
                continue
            f = (values[ch.name] - lo) / (hi - lo)
            if ch.kind == "Intensity":
                out.setdefault("level", min(max(f, 0.0), 1.0))
            elif ch.kind in ("Zoom", "Pan", "Tilt"):
                a, b = ch.angles
                deg = a + f * (b - a)
                key = {"Zoom": "cone_deg", "Pan": "pan_deg", "Tilt": "tilt_deg"}[ch.kind]
                out.setdefault(key, deg / 2.0 if ch.kind == "Zoom" else deg)
        if self.yoke is not None and "pan_deg" in out and "tilt_deg" in out:
            out["aim"] = tuple(float(x) for x in yk.aim(
                self.yoke, math.radians(out["pan_deg"]), math.radians(out["tilt_deg"])))
        mix = {s.channel.color: (values[s.channel.name] - s.range()[0]) /
               (s.range()[1] - s.range()[0]) for s in self.by_kind("ColorIntensity")}
        if mix:
            w = mix.get("White", 0.0)
            out["color"] = tuple(round(w + mix.get(c, 0.0), 6) for c in ("Red", "Green",
                                                                          "Blue"))
        return out


def _linear(x: float, angles: tuple[float, float], lo: int, hi: int, key: str, limit: Any,
            slack_deg: float) -> int:
    """DMX value for angle ``x`` [°] linear over ``angles`` (at lo, at hi)."""
    a, b = angles
    if not min(a, b) - slack_deg * TOL <= x <= max(a, b) + slack_deg * TOL:
        raise limit(key, f"{x:g}° is outside the fixture's range {min(a, b):g}.."
                    f"{max(a, b):g}°")
    f = min(max((x - a) / (b - a), 0.0), 1.0)
    return lo + round(f * (hi - lo))


def _mix(color: tuple[float, float, float], emitters: set[str]) -> dict[str, float]:
    """Emitter fractions 0..1 that mix ``color`` (max component → full)."""
    m = max(color)
    if m <= 0:
        return dict.fromkeys(EMITTERS, 0.0)
    c = [x / m for x in color]
    w = min(c) if "White" in emitters else 0.0
    return {"Red": c[0] - w, "Green": c[1] - w, "Blue": c[2] - w, "White": w}


def blackout(values: dict[str, int], intensity: set[str]) -> dict[str, int]:
    """``values`` with every intensity slot at 0 and the rest as they are."""
    return {k: 0 if k in intensity else v for k, v in values.items()}


def fixture_map(profile: Profile, mode: str, part: str | None, yoke_keys: dict[str, Any],
                park: dict[str, Any], lamp_aim: tuple, lamp_up: tuple, where: Any,
                slew: Slew = DEFAULT, park_mode: str = "merge") -> FixtureMap:
    """Build and check a lamp's FixtureMap; ``where(key, msg)`` makes the one-line error."""
    slots = profile.layout(mode)
    if part is not None:
        slots = [s for s in slots if s.channel.name == part]
        if not slots:
            raise where("part", f"mode '{mode}' has no channel '{part}'")
    if not slots:
        raise where("mode", f"mode '{mode}' has no channels")
    names = {s.channel.name: s for s in slots}
    pk: dict[str, int] = {}
    for k, v in park.items():
        if k not in names:
            raise where(f"park.{k}", f"is not a channel of mode '{mode}' (channels: "
                        + ", ".join(list(names)[:8]) + ")")
        full = names[k].full
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= full:
            raise where(f"park.{k}", f"must be a DMX value 0..{full}, got {v!r}")
        pk[k] = v
    pan = [s for s in slots if s.channel.modeled and s.channel.kind == "Pan"]
    tilt = [s for s in slots if s.channel.modeled and s.channel.kind == "Tilt"]
    yoke = None
    if pan and tilt:
        rp = tuple(math.radians(a) for a in sorted(pan[0].channel.angles))
        rt = tuple(math.radians(a) for a in sorted(tilt[0].channel.angles))
        home = {k: math.radians(v) for k, v in yoke_keys.items() if k.endswith("home_deg")}
        yoke = yk.make_yoke(yoke_keys.get("axis", lamp_aim), yoke_keys.get("zero", lamp_up),
                            rp, rt, home.get("pan_home_deg"), home.get("tilt_home_deg"))
    elif yoke_keys:
        raise where("yoke", "the mode has no Pan and Tilt channels to move a yoke")
    if park_mode not in PARK_MODES:
        raise where("park_mode", f"must be one of {', '.join(PARK_MODES)}; got '{park_mode}'")
    return FixtureMap(profile=profile, mode=mode, slots=tuple(slots), yoke=yoke, park=pk,
                      slew=slew, park_mode=park_mode)


__all__ = ["ConfigError", "FIELD", "PARK_MODES", "FixtureMap", "Slew", "blackout",
           "fixture_map"]
