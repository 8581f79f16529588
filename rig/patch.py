"""The rig patch: which device drives each lamp and how twin parameters map to device units.

Parsed from the config's ``[rig]`` section (keys in docs/rig.md). Per lamp: the bus URL, the
Modbus unit id or the DMX start channel (8- or 16-bit), and the maps

- level [0..1] → register word round(level · 65535) or DMX value round(level · 255 | 65535),
  within ``level_min``..``level_max``;
- door angle [°] → motor steps round(offset + steps_per_deg · angle), within min..max steps;
- cone half-angle [°] → zoom motor steps, the same way (Modbus), or a DMX zoom channel linear
  over ``zoom_deg = [lo, hi]``.

A twin door limit of ±180° (no door) maps to the door's open end of travel; a lamp without a
cone maps to the widest zoom. Anything else outside a device's range is a
:class:`rig.errors.LimitError`, raised before any bus is opened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from rig.devices import parse_url
from rig.errors import ConfigError, LimitError
from rig.regmap import load_regmap
from rig.section import Section
from twin.scene import Lamp

if TYPE_CHECKING:
    from rig.dmx_fixture import FixtureMap

DOORS = ("x_min", "x_max", "y_min", "y_max")
MOTORS = tuple(f"door_{d}" for d in DOORS) + ("cone",)
S16 = (-32768, 32767)
TOL = 1e-9
#: the coarsest motor step accepted [°]: a setting reaches the device within half a step
MAX_STEP_DEG = 1.0


def _deg(rad: float) -> float:
    """Degrees [°], rounded to 1e-9° so that 30° read from a file maps back to exactly 30."""
    return round(math.degrees(rad), 9)


@dataclass(frozen=True)
class StepMap:
    """Angle [°] → motor steps: steps = offset + steps_per_deg · angle, within [min, max]."""

    steps_per_deg: float
    offset: float
    min: int
    max: int

    def steps(self, deg: float) -> float:
        """Motor position [steps] (unrounded) for ``deg`` [°]."""
        return self.offset + self.steps_per_deg * deg

    def deg(self, steps: float) -> float:
        """Angle [°] at motor position ``steps``."""
        return (steps - self.offset) / self.steps_per_deg

    def deg_range(self) -> tuple[float, float]:
        """The angles [°] the travel min..max reaches, low to high."""
        a, b = self.deg(self.min), self.deg(self.max)
        return (min(a, b), max(a, b))


@dataclass(frozen=True)
class LampPatch:
    """How one lamp is driven: ``kind`` "modbus" (a lamp node) or "dmx" (a dimmer)."""

    lamp: str
    bus: str
    kind: str
    unit: int | None = None
    dmx: int | None = None
    bits: int = 16
    level_min: float = 0.0
    level_max: float = 1.0
    doors: StepMap | None = None
    cone: StepMap | None = None
    zoom_deg: tuple[float, float] | None = None
    file: str | None = None  # the config holding this patch, named by limit errors
    fixture: FixtureMap | None = None  # an OFL profile's mode (rig.dmx_fixture)

    @property
    def level_full(self) -> int:
        """Device value of full level: 65535 (Modbus, 16-bit DMX) or 255 (8-bit DMX)."""
        return 255 if self.kind == "dmx" and self.bits == 8 else 65535

    @property
    def width(self) -> int:
        """DMX channels per parameter (1 for 8-bit, 2 for 16-bit coarse + fine)."""
        return self.bits // 8

    @property
    def footprint(self) -> int:
        """DMX channels the lamp occupies from its first channel."""
        if self.fixture is not None:
            return self.fixture.span
        return self.width * (2 if self.zoom_deg else 1)

    @property
    def first_channel(self) -> int:
        """The lamp's first DMX channel (a fixture ``part`` may start after ``dmx``)."""
        return int(self.dmx) + (self.fixture.first if self.fixture is not None else 0)

    def device_values(self, lamp: Lamp, sets: frozenset[str] = frozenset()
                      ) -> dict[str, int]:
        """Device units for the lamp state ``lamp`` (after its settings); checks limits.
        ``sets``: the twin fields the cue sets (how a fixture's park merges with it).

        Modbus: {"level": word, "door_x_min": steps, ..., "cone": steps}; DMX: {"level": v,
        ["zoom": v]}. Parameters the patch does not map get the register-map defaults.
        """
        out: dict[str, int] = {}
        lvl = float(lamp.level)
        if not self.level_min - TOL <= lvl <= self.level_max + TOL:
            raise self._limit("level", f"{lvl:g} is outside the patched range "
                              f"{self.level_min:g}..{self.level_max:g}")
        if self.fixture is not None:
            return self.fixture.encode(lamp, self._limit, sets)
        out["level"] = min(max(round(lvl * self.level_full), 0), self.level_full)
        if self.kind == "dmx":
            if self.zoom_deg:
                lo, hi = self.zoom_deg
                cone = hi if lamp.cone is None else _deg(lamp.cone)
                if not lo - TOL <= cone <= hi + TOL:
                    raise self._limit("cone_deg", f"{cone:g}° is outside the zoom range "
                                      f"{lo:g}..{hi:g}°")
                f = min(max((cone - lo) / (hi - lo), 0.0), 1.0)
                out["zoom"] = round(f * (self.level_full))
            return out
        rm = load_regmap()
        defaults = {m: rm.holding[f"{m}_sp"].default for m in MOTORS}
        if self.doors is None:
            out.update({f"door_{d}": defaults[f"door_{d}"] for d in DOORS})
        else:
            lims = lamp.doors.limits() if lamp.doors is not None else (-math.pi, math.pi) * 2
            for d, rad in zip(DOORS, lims, strict=True):
                out[f"door_{d}"] = self._steps(self.doors, _deg(rad), f"doors_deg.{d}",
                                               sentinel=abs(rad) >= math.pi - TOL)
        if self.cone is None:
            out["cone"] = defaults["cone"]
        else:
            deg = 180.0 if lamp.cone is None else _deg(lamp.cone)
            out["cone"] = self._steps(self.cone, deg, "cone_deg", sentinel=lamp.cone is None)
        return out

    def _steps(self, m: StepMap, deg: float, key: str, sentinel: bool) -> int:
        s = m.steps(deg)
        if sentinel:  # "no door" / "no cone": the open end of travel
            return int(min(max(round(s), m.min), m.max))
        if not m.min - 0.5 <= s <= m.max + 0.5:
            lo, hi = m.deg_range()
            raise self._limit(key, f"{deg:g}° needs {s:.0f} steps, outside the travel "
                              f"{m.min}..{m.max} steps ({lo:g}..{hi:g}°)")
        return int(min(max(round(s), m.min), m.max))

    def twin_values(self, dev: dict[str, int]) -> dict[str, Any]:
        """Device units back to twin units: level [1], cone_deg [°], doors_deg [°]; a
        fixture also pan_deg, tilt_deg [°], aim and color (rig.dmx_fixture)."""
        if self.fixture is not None:
            return self.fixture.decode(dev)
        out: dict[str, Any] = {"level": dev["level"] / self.level_full}
        if self.kind == "dmx":
            if self.zoom_deg and "zoom" in dev:
                lo, hi = self.zoom_deg
                out["cone_deg"] = lo + dev["zoom"] / self.level_full * (hi - lo)
            return out
        if self.cone is not None:
            out["cone_deg"] = self.cone.deg(dev["cone"])
        if self.doors is not None:
            out["doors_deg"] = {d: self.doors.deg(dev[f"door_{d}"]) for d in DOORS}
        return out

    def _limit(self, key: str, msg: str) -> LimitError:
        return LimitError(f"{msg}; nothing was sent", file=self.file,
                          where=f"lamp '{self.lamp}'", key=key)


@dataclass(frozen=True)
class RigPatch:
    """The [rig] section: lamp patches and the apply parameters.

    ``fade_ms`` [ms], ``motor_speed`` [steps/s], ``motor_accel`` [steps/s²] are written to
    every node with each cue; ``timeout_s`` [s] bounds the wait for motion and fades;
    ``retries`` and ``backoff_s`` [s] (doubling) bound the retry of a failed request.
    ``sensors``: the lux sensors of ``[[rig.sensors]]`` (rig/sensors.py).
    """

    file: str
    lamps: dict[str, LampPatch] = field(default_factory=dict)
    fade_ms: int = 0
    motor_speed: int = 4000
    motor_accel: int = 20000
    timeout_s: float = 30.0
    retries: int = 3
    backoff_s: float = 0.05
    sensors: tuple = ()


def parse_rig_section(sec: Section, cfg: Any) -> RigPatch:
    """SECTION_PARSERS["rig"]: validate the [rig] section against the config's lamps."""
    names = {lp.name for lp in cfg.scene.lamps}
    fade = sec.integer("fade_ms", 0, lo=0, hi=65535)
    speed = sec.integer("motor_speed", 4000, lo=1, hi=65535)
    accel = sec.integer("motor_accel", 20000, lo=1, hi=65535)
    timeout = sec.number("timeout_s", 30.0, lo=0.0, lo_open=True)
    retries = sec.integer("retries", 3, lo=0, hi=10)
    backoff = sec.number("backoff_s", 0.05, lo=0.0)
    lamps: dict[str, LampPatch] = {}
    units: dict[tuple[str, int], str] = {}
    channels: dict[str, list[tuple[int, int, str]]] = {}
    scene_lamps = {lp.name: lp for lp in cfg.scene.lamps}
    for s in sec.tables("lamps", "[rig] lamp"):
        lp = _parse_lamp(s, names, scene_lamps)
        if lp.lamp in lamps:
            raise s.error("lamp", f"lamp '{lp.lamp}' is patched twice")
        if lp.kind == "modbus":
            other = units.setdefault((lp.bus, lp.unit), lp.lamp)
            if other != lp.lamp:
                raise s.error("unit", f"unit {lp.unit} on '{lp.bus}' is already lamp '{other}'")
        else:
            lo, hi = lp.first_channel, lp.first_channel + lp.footprint - 1
            for a, b, who in channels.get(lp.bus, []):
                if lo <= b and a <= hi:
                    raise s.error("dmx", f"channels {lo}..{hi} overlap lamp '{who}' "
                                  f"({a}..{b}) on '{lp.bus}'")
            channels.setdefault(lp.bus, []).append((lo, hi, lp.lamp))
        lamps[lp.lamp] = lp
    from rig.sensors import parse_sensors

    sensors = parse_sensors(sec, cfg, units)
    sec.finish()
    return RigPatch(file=sec.file, lamps=lamps, fade_ms=fade, motor_speed=speed,
                    motor_accel=accel, timeout_s=timeout, retries=retries, backoff_s=backoff,
                    sensors=sensors)


def _parse_lamp(s: Section, names: set[str], scene_lamps: dict[str, Lamp]) -> LampPatch:
    name = s.string("lamp")
    if name not in names:
        raise s.error("lamp", f"no lamp named '{name}' in the config")
    s.where = f"[rig] lamp '{name}'"
    bus = s.string("bus")
    try:
        url = parse_url(bus)
    except ValueError as exc:
        raise s.error("bus", str(exc)) from None
    if not s.has("unit") and not s.has("dmx"):
        raise s.missing("unit", "give either 'unit' (a Modbus lamp node) or 'dmx' (a DMX "
                        "start channel)", alternatives=("dmx",))
    if s.has("unit") == s.has("dmx"):
        raise s.error("unit", "give either 'unit' (a Modbus lamp node) or 'dmx' (a DMX start "
                      "channel), not both or neither")
    kind = "modbus" if s.has("unit") else "dmx"
    if kind not in url.kinds():
        raise s.error("bus", f"'{bus}' cannot carry {kind}; use "
                      + ("a modbus-rtu:, modbus-tcp: or sim bus" if kind == "modbus"
                         else "a dmx: or sim bus"))
    lmin = s.number("level_min", 0.0, lo=0.0, hi=1.0)
    lmax = s.number("level_max", 1.0, lo=0.0, hi=1.0)
    if lmin > lmax:
        raise s.error("level_min", f"must be <= level_max ({lmax:g}), got {lmin:g}")
    if kind == "modbus":
        unit = s.integer("unit", lo=1, hi=247)
        doors = _step_map(s, "doors")
        cone = _step_map(s, "cone")
        for key in ("bits", "zoom_deg", "fixture", "mode", "part", "park", "park_mode", "yoke",
                    "slew"):
            if s.has(key):
                raise s.error(key, "is a DMX key; this lamp is a Modbus node ('unit')")
        s.finish()
        return LampPatch(lamp=name, bus=bus, kind=kind, unit=unit, file=s.file, level_min=lmin,
                         level_max=lmax, doors=doors, cone=cone)
    if s.has("fixture"):
        return _parse_fixture_lamp(s, name, bus, lmin, lmax, scene_lamps[name])
    for key in ("mode", "part", "park", "park_mode", "yoke", "slew"):
        if s.has(key):
            raise s.error(key, "needs a fixture profile ('fixture')")
    bits = s.integer("bits", 8)
    if bits not in (8, 16):
        raise s.error("bits", f"must be 8 or 16, got {bits}")
    start = s.integer("dmx", lo=1, hi=512)
    zoom = s.vector("zoom_deg", None, n=2, lo=0.0, hi=180.0)
    if zoom is not None and not zoom[0] < zoom[1]:
        raise s.error("zoom_deg", f"must be [narrow, wide] with narrow < wide, got {list(zoom)}")
    for key in ("doors", "cone"):
        if s.has(key):
            raise s.error(key, "needs a Modbus lamp node ('unit'); a DMX dimmer has no motors")
    lp = LampPatch(lamp=name, bus=bus, kind=kind, dmx=start, bits=bits, file=s.file,
                   level_min=lmin,
                   level_max=lmax, zoom_deg=zoom)
    if start + lp.footprint - 1 > 512:
        raise s.error("dmx", f"channels {start}..{start + lp.footprint - 1} run past 512")
    s.finish()
    return lp


def _parse_fixture_lamp(s: Section, name: str, bus: str, lmin: float, lmax: float,
                        lamp: Lamp) -> LampPatch:
    """A DMX lamp patched with an OFL profile: ``fixture`` (path, relative to the config),
    ``mode``, optional ``part`` (one channel of a multi-channel dimmer pack), ``park``
    {channel: value} and ``park_mode`` ("merge" with cues, the default, or "hold"),
    ``yoke`` {axis, zero, pan_home_deg, tilt_home_deg} and ``slew``
    {pan_deg_s, tilt_deg_s, zoom_s} (rig.fixture_motion)."""
    from pathlib import Path

    from rig.dmx_fixture import PARK_MODES, fixture_map
    from rig.ofl import load_profile

    for key in ("bits", "zoom_deg"):
        if s.has(key):
            raise s.error(key, "comes from the fixture profile; remove it")
    rel = s.string("fixture")
    path = Path(rel) if Path(rel).is_absolute() else Path(s.file).parent / rel
    if not path.is_file():
        raise s.error("fixture", f"no fixture profile at '{path}'")
    try:
        profile = load_profile(path)
        mode = s.string("mode")
        if mode not in profile.modes:
            raise s.error("mode", f"'{mode}' is not a mode of {path.name} (modes: "
                          + ", ".join(profile.modes) + ")")
        part = s.string("part", None)
        park = s.table("park", None, where=f"{s.where}: park")
        park_d = {k: park.raw(k) for k in park.keys()} if park is not None else {}
        park_mode = s.string("park_mode", "merge", choices=PARK_MODES)
        y = s.table("yoke", None, where=f"{s.where}: yoke")
        yk: dict[str, Any] = {}
        if y is not None:
            for k in ("axis", "zero"):
                if y.has(k):
                    yk[k] = y.vector(k, nonzero=True)
            for k in ("pan_home_deg", "tilt_home_deg"):
                if y.has(k):
                    yk[k] = y.number(k)
            y.finish()
            if "zero" in yk and _parallel(yk.get("axis", lamp.aim), yk["zero"]):
                raise y.error("zero", "is along the yoke's axis, so it gives pan no zero: "
                              "give a direction across the axis (the way a positive tilt "
                              "leans at the pan home)")
        fm = fixture_map(profile, mode, part, yk, park_d, lamp.aim, lamp.up, s.error,
                         _slew(s), park_mode)
    except ConfigError as exc:
        if exc.file == s.file:
            raise
        raise s.error("fixture", f"{path.name}: {exc.reason}" + (
            f" ({exc.where})" if exc.where else "")) from None
    start = s.integer("dmx", lo=1, hi=512)
    lp = LampPatch(lamp=name, bus=bus, kind="dmx", dmx=start, bits=8, file=s.file,
                   level_min=lmin, level_max=lmax, fixture=fm,
                   zoom_deg=fm.zoom_range())
    if lp.first_channel + lp.footprint - 1 > 512:
        raise s.error("dmx", f"channels {lp.first_channel}..{lp.first_channel + lp.footprint - 1}"
                      " run past 512")
    s.finish()
    return lp


def _step_map(s: Section, key: str) -> StepMap | None:
    t = s.table(key, None, where=f"{s.where}: {key}")
    if t is None:
        return None
    spd = t.number("steps_per_deg")
    if not abs(spd) >= 1.0 / MAX_STEP_DEG:
        raise t.error("steps_per_deg", f"must resolve {MAX_STEP_DEG:g}° (|steps_per_deg| >= "
                      f"{1.0 / MAX_STEP_DEG:g}), got {spd:g}: one step would be {_step(spd)}, "
                      "so a setting would be lost in the rounding to whole steps")
    offset = t.number("offset", 0.0)
    lo = t.integer("min", lo=S16[0], hi=S16[1])
    hi = t.integer("max", lo=S16[0], hi=S16[1])
    if lo >= hi:
        raise t.error("min", f"must be < max ({hi}), got {lo}")
    t.finish()
    m = StepMap(steps_per_deg=spd, offset=offset, min=lo, max=hi)
    a, b = m.deg_range()
    if b < -180.0 or a > 180.0:
        raise t.error("offset", f"the travel {lo}..{hi} steps reaches {a:g}..{b:g}°, no "
                      "angle a door or cone can have (-180..180°)")
    return m


def _step(spd: float) -> str:
    return "infinitely many degrees" if spd == 0 else f"{1.0 / abs(spd):g}°"


def rig_patch(cfg: Any) -> RigPatch:
    """The config's patch; a config without [rig] has no patched lamps."""
    patch = cfg.patch
    if patch is None:
        raise ConfigError("has no [rig] section: no lamp is patched to a device",
                          file=cfg.path)
    return patch


def device_limits(cfg: Any) -> dict[str, dict[str, Any]]:
    """What each patched lamp's device can do, in twin units (for the planner's snapping).

    Per lamp name: ``kind`` ("modbus"/"dmx"); ``level`` (min, max) [1] and ``level_step`` [1]
    (1/65535 or 1/255); ``cone_deg`` (min, max) [°] or None when the cone is not driven, and
    ``cone_step_deg`` [°] per step/DMX value; ``doors_deg`` {"x_min": (min, max), ...} [°] or
    None, and ``doors_step_deg`` [°]. Lamps not in the patch are absent (not controllable).
    """
    patch = cfg.patch
    out: dict[str, dict[str, Any]] = {}
    if patch is None:
        return out
    for name, lp in patch.lamps.items():
        d: dict[str, Any] = {"kind": lp.kind, "level": (lp.level_min, lp.level_max),
                             "level_step": 1.0 / lp.level_full, "cone_deg": None,
                             "cone_step_deg": None, "doors_deg": None, "doors_step_deg": None}
        if lp.cone is not None:
            d["cone_deg"] = lp.cone.deg_range()
            d["cone_step_deg"] = 1.0 / abs(lp.cone.steps_per_deg)
        if lp.zoom_deg is not None:
            d["cone_deg"] = lp.zoom_deg
            d["cone_step_deg"] = (lp.zoom_deg[1] - lp.zoom_deg[0]) / lp.level_full
        if lp.fixture is not None:
            d.update(_fixture_limits(lp.fixture))
        if lp.doors is not None:
            d["doors_deg"] = dict.fromkeys(DOORS, lp.doors.deg_range())
            d["doors_step_deg"] = 1.0 / abs(lp.doors.steps_per_deg)
        out[name] = d
    return out


def _fixture_limits(fm: FixtureMap) -> dict[str, Any]:
    """device_limits of a fixture lamp: level and cone steps from its slots' widths, and
    for a moving light ``yoke`` (twin.yoke.Yoke, ranges in rad) with ``pan_step_deg``,
    ``tilt_step_deg`` [°] per DMX value."""
    d: dict[str, Any] = {}
    for kind, key in (("Intensity", "level_step"), ("Zoom", "cone_step_deg"),
                      ("Pan", "pan_step_deg"), ("Tilt", "tilt_step_deg")):
        sl = fm.by_kind(kind)
        if not sl:
            continue
        lo, hi = sl[0].range()
        span = 1.0 if kind == "Intensity" else abs(sl[0].channel.angles[1]
                                                   - sl[0].channel.angles[0])
        d[key] = span / (hi - lo) / (2.0 if kind == "Zoom" else 1.0)
    if not fm.by_kind("Intensity"):
        d["level"] = None
    d["yoke"] = fm.yoke
    return d


def _slew(s: Section) -> Any:
    """The ``slew`` table of a fixture lamp: its motors' rates (rig.fixture_motion)."""
    import dataclasses

    from rig.fixture_motion import DEFAULT

    t = s.table("slew", None, where=f"{s.where}: slew")
    if t is None:
        return DEFAULT
    kw = {}
    for k in ("pan_deg_s", "tilt_deg_s", "zoom_s"):
        if t.has(k):
            kw[k] = t.number(k, lo=1e-3, hi=1e6)
    t.finish()
    return dataclasses.replace(DEFAULT, **kw)


def _parallel(a: Any, b: Any) -> bool:
    """Whether the nonzero vectors ``a`` and ``b`` lie along one line (within 1e-6 rad)."""
    import numpy as np

    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.linalg.norm(np.cross(a, b)) <= 1e-6 * np.linalg.norm(a) * np.linalg.norm(b))
