"""Light sensors on the bus: the ``[[rig.sensors]]`` tables, and reading them.

    [[rig.sensors]]
    name = "face"
    target = "face"                 # or position = [x, y, z] and normal = [x, y, z]
    bus = "modbus-rtu:/dev/ttyUSB0?baud=115200"
    unit = 10
    register = 0                    # input register (FC04) of the value
    format = "float32"              # "float32" (2 registers), "u32" (2) or "u16" (1)
    word_order = "big"              # float32/u32: "big" = high word first, "little" = low first
    scale = 1.0                     # u16/u32: lux per count
    class = "B"                     # or uncertainty = 0.05 (relative, 1 sigma)
    systematic = 0.02               # optional: its calibration error (relative, 1 sigma)
    max_lux = 20000.0               # saturation [lx]

A sensor that does not answer, reads an impossible value (NaN, infinite, negative, beyond
its format), saturates (at or above ``max_lux``), is reported by name and left out; nobody
retries it beyond the patch's ``retries``. The generic lux-sensor register map that the
simulators serve is in docs/registers.md.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass
from typing import Any

from rig.backends import bus_url
from rig.devices import parse_url
from rig.errors import ConfigError, DeviceError, DeviceRefused
from rig.readings import METER_CLASSES
from rig.section import Section

FORMATS = {"float32": 2, "u32": 2, "u16": 1}
WORD_ORDERS = ("big", "little")


@dataclass(frozen=True)
class Sensor:
    """One lux sensor: ``name``; where it sits (``target`` name, or ``position`` [m] and
    unit ``normal``); ``bus`` URL and Modbus ``unit``; the value's input ``register``,
    ``format``, ``word_order`` and ``scale`` [lx per count]; its relative 1σ
    ``uncertainty`` (``klass`` when given as a DIN 5032-7 class) read to read, and the 1σ
    of its calibration error, ``systematic``, shared by all its readings; ``max_lux``
    [lx]."""

    name: str
    bus: str
    unit: int
    register: int
    format: str
    uncertainty: float
    max_lux: float
    target: str | None = None
    position: tuple[float, float, float] | None = None
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    word_order: str = "big"
    scale: float = 1.0
    klass: str | None = None
    systematic: float = 0.0

    @property
    def count(self) -> int:
        """Registers the value occupies."""
        return FORMATS[self.format]

    def decode(self, words: list[int]) -> float:
        """The illuminance [lx] in ``words`` (as read from :attr:`register`)."""
        if self.format == "u16":
            return words[0] * self.scale
        hi, lo = (words[0], words[1]) if self.word_order == "big" else (words[1], words[0])
        raw = struct.pack(">HH", hi, lo)
        if self.format == "float32":
            return struct.unpack(">f", raw)[0]
        return struct.unpack(">I", raw)[0] * self.scale

    def encode(self, lux: float) -> list[int]:
        """Words that :meth:`decode` reads as ``lux`` (for simulators and tests)."""
        if self.format == "u16":
            return [min(max(round(lux / self.scale), 0), 0xFFFF)]
        if self.format == "float32":
            raw = struct.pack(">f", lux)
        else:
            raw = struct.pack(">I", min(max(round(lux / self.scale), 0), 0xFFFFFFFF))
        hi, lo = struct.unpack(">HH", raw)
        return [hi, lo] if self.word_order == "big" else [lo, hi]

    @property
    def full_scale(self) -> float:
        """The largest value the format can carry [lx]."""
        return {"u16": 0xFFFF * self.scale, "u32": 0xFFFFFFFF * self.scale,
                "float32": 3.4e38}[self.format]


def parse_sensors(sec: Section, cfg: Any, lamp_units: dict[tuple[str, int], str]
                  ) -> tuple[Sensor, ...]:
    """The ``[[rig.sensors]]`` tables of a [rig] section; ``lamp_units`` maps (bus, unit)
    to the lamp patched there, which a sensor may not share."""
    targets = {t.name for t in cfg.scene.targets}
    out: list[Sensor] = []
    seen: dict[tuple[str, int], str] = {}
    for s in sec.tables("sensors", "[rig] sensor"):
        sensor = _sensor(s, targets)
        if any(x.name == sensor.name for x in out):
            raise s.error("name", f"two sensors are named '{sensor.name}'")
        key = (sensor.bus, sensor.unit)
        other = lamp_units.get(key) or seen.get(key)
        if other is not None:
            raise s.error("unit", f"unit {sensor.unit} on '{sensor.bus}' is already "
                          f"'{other}'")
        seen[key] = f"sensor '{sensor.name}'"
        out.append(sensor)
    return tuple(out)


def _sensor(s: Section, targets: set[str]) -> Sensor:
    name = s.string("name")
    if not name or not name.strip():
        raise s.error("name", "must not be empty")
    s.where = f"[rig] sensor '{name}'"
    target = s.string("target", None)
    if target is not None:
        if target not in targets:
            raise s.error("target", f"no target named '{target}' in the config")
        for key in ("position", "normal"):
            if s.has(key):
                raise s.error(key, "give either 'target' or 'position' (and 'normal'), "
                              "not both")
        pos, nrm = None, (0.0, 0.0, 1.0)
    else:
        if not s.has("position"):
            raise s.error("target", "give 'target' (a target name) or 'position'")
        pos = s.vector("position")
        nrm = s.vector("normal", (0.0, 0.0, 1.0), nonzero=True)
    bus = s.string("bus")
    try:
        url = parse_url(bus)
    except ValueError as exc:
        raise s.error("bus", str(exc)) from None
    if "modbus" not in url.kinds():
        raise s.error("bus", f"'{bus}' cannot carry Modbus; use a modbus-rtu:, modbus-tcp: "
                      "or sim bus")
    unit = s.integer("unit", lo=1, hi=247)
    fmt = s.string("format", "float32", choices=FORMATS)
    register = s.integer("register", 0, lo=0, hi=65536 - FORMATS[fmt])
    order = s.string("word_order", "big", choices=WORD_ORDERS)
    if fmt == "u16" and s.has("word_order"):
        raise s.error("word_order", "a u16 value is one register: it has no word order")
    scale = s.number("scale", 1.0, lo=0.0, lo_open=True)
    if fmt == "float32" and s.has("scale"):
        raise s.error("scale", "a float32 value is in lux already: no scale")
    if s.has("class") == s.has("uncertainty"):
        raise s.error("class", "give either 'class' (L, A, B, C) or 'uncertainty' "
                      "(relative, 1 sigma), not both or neither")
    klass = s.string("class", None, choices=METER_CLASSES)
    u = METER_CLASSES[klass] / 2 if klass else s.number("uncertainty", lo=0.0, lo_open=True,
                                                        hi=1.0)
    max_lux = s.number("max_lux", lo=0.0, lo_open=True)
    systematic = s.number("systematic", 0.0, lo=0.0, hi=1.0)
    s.finish()
    return Sensor(name=name, bus=bus, unit=unit, register=register, format=fmt,
                  uncertainty=u, max_lux=max_lux, target=target, position=pos, normal=nrm,
                  word_order=order, scale=scale, klass=klass, systematic=systematic)


def sensor_place(sensor: Sensor, scene: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(position [m], normal) of the sensor in ``scene`` (its target's, when it names one)."""
    if sensor.target is not None:
        t = next(t for t in scene.targets if t.name == sensor.target)
        return t.position, t.normal
    return sensor.position, sensor.normal  # type: ignore[return-value]


# -- reading ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorReading:
    """What one sensor gave: ``lux`` [lx] (None when left out) and ``problem`` (why it was
    left out: no answer, impossible value, saturated)."""

    sensor: Sensor
    lux: float | None
    problem: str | None = None

    @property
    def ok(self) -> bool:
        return self.problem is None


def check_value(sensor: Sensor, lux: float) -> str | None:
    """Why a decoded value cannot be used, or None."""
    if not math.isfinite(lux):
        return f"reads an impossible value ({lux})"
    if lux < 0:
        return f"reads an impossible value ({lux:.4g} lx < 0)"
    if lux >= sensor.max_lux * (1 - 1e-6) or lux >= sensor.full_scale * (1 - 1e-9):
        return f"is saturated ({lux:.6g} lx, at or above its max_lux {sensor.max_lux:g})"
    return None


def read_sensor(bus: Any, sensor: Sensor, retries: int = 1, backoff_s: float = 0.02
                ) -> SensorReading:
    """Read ``sensor`` once: a read is idempotent, so a lost reply or a busy answer is
    tried again ``retries`` times with doubling backoff (no more: a bad sensor is not
    chased); an exception 01/02/03 is final."""
    for attempt in range(retries + 1):
        try:
            words = bus.read_input(sensor.unit, sensor.register, sensor.count)
            break
        except DeviceRefused as exc:
            if exc.code not in (4, 5, 6) or attempt == retries:
                return SensorReading(sensor, None, f"refused the read ({exc})")
        except DeviceError as exc:
            if attempt == retries:
                return SensorReading(sensor, None, f"did not answer ({exc})")
        time.sleep(backoff_s * 2 ** attempt)
        bus.recover_quietly()
    lux = sensor.decode(words)
    problem = check_value(sensor, lux)
    return SensorReading(sensor, None if problem else lux, problem)


def sensors_of(cfg: Any) -> tuple[Sensor, ...]:
    """The config's sensors (none without a [rig] section or sensors in it)."""
    patch = cfg.patch
    return tuple(getattr(patch, "sensors", ()) or ())


def need_sensors(cfg: Any, what: str) -> tuple[Sensor, ...]:
    got = sensors_of(cfg)
    if not got:
        raise ConfigError(f"has no [[rig.sensors]]: {what} needs light sensors on the bus",
                          file=cfg.path)
    return got


def sensor_url(sensor: Sensor, backends: tuple[str, ...]) -> str:
    """The bus a sensor is read on: its own, unless a ``--backend`` overrides it (``BUS=URL``
    naming its bus, else a URL that carries Modbus), as for lamps (:func:`bus_url`)."""
    return bus_url(sensor.bus, "modbus", backends)


class SensorBuses:
    """The buses of a set of sensors (one per effective URL), used as a context manager: it
    joins this thread's bus session (:mod:`rig.bussession`) or starts its own, so the
    sensors are read through the handle the lamps' applies use on the same line, under the
    same lock, and no other controller sends on their buses meanwhile (a bus another one
    holds is BusBusy, nothing sent). A bus that cannot be opened makes its sensors'
    readings "could not be reached", not an error: the others are read."""

    def __init__(self, sensors: tuple[Sensor, ...], backends: tuple[str, ...] = ()) -> None:
        self.sensors, self.backends = sensors, backends
        self.of: dict[str, Any] = {}
        self.unreachable: dict[str, str] = {}
        self._session: Any = None

    def _open(self) -> None:
        from rig.bussession import shared_bus

        for s in self.sensors:
            url = sensor_url(s, self.backends)
            kw = {"line": s.bus} if url.startswith("sim") else {}
            key = f"{url}|{s.bus}" if kw else url
            if key not in self.unreachable:
                try:
                    self.of[s.name] = shared_bus(url, "modbus", **kw)
                except DeviceError as exc:
                    self.unreachable[key] = str(exc)
            if key in self.unreachable:
                self.of[s.name] = None
                self.unreachable[s.name] = self.unreachable[key]

    def read(self, sensor: Sensor, retries: int = 1, backoff_s: float = 0.02
             ) -> SensorReading:
        bus = self.of[sensor.name]
        if bus is None:
            return SensorReading(sensor, None, "did not answer (its bus could not be "
                                 f"opened: {self.unreachable[sensor.name]})")
        return read_sensor(bus, sensor, retries, backoff_s)

    def __enter__(self) -> SensorBuses:
        from rig.bussession import BusSession

        urls = [sensor_url(s, self.backends) for s in self.sensors]
        self._session = BusSession(urls, "a light-sensor read")
        self._session.__enter__()
        try:
            self._open()
        except BaseException:
            self._session.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self._session.__exit__(*exc)
