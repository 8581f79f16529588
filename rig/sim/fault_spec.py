"""Fault specs: the one way faults are set on a simulated node from outside.

A spec names a unit and some fields of :class:`rig.sim.faults.Faults`, e.g.
``"unit=1 drop_replies=3"`` or ``"unit=2 stall=cone,door_x_min"``. `rig sim --fault` parses
its text with :func:`parse_fault`; a JSON body (the control API) or keyword arguments (a
test fixture) go through :func:`check_fields`, which takes the same values as numbers or as
text. :func:`apply_spec` sets the checked fields on a node's faults. Fields not named keep
their value, so several specs for one unit add up.

Fields: ``drop_replies``, ``drop_requests``, ``corrupt_crc``, ``exception_count``,
``delay_count``, ``disconnect_after`` (counts ≥ 0); ``drop_fc``, ``exception_fc``
(function codes 1..127); ``exception`` (a Modbus exception code 1..255; without
``exception_count`` it answers the next request only); ``delay_s`` [s] (0..60);
``stall`` (motor names, comma-separated; ``none`` frees them); ``drop_rate`` (0..1, the
chance each reply is lost) and ``drop_request_rate`` (0..1, the chance each request is lost
on the way, not acted on), each drawn from its own generator seeded by the seed and the unit.
Errors are :class:`FaultSpecError`, one line that names the field.

:class:`Injector` is the one place the three outside ways (`--fault`, the control API,
stdin) set faults: it also refuses what cannot act on the unit as served (``corrupt_crc``
where no RTU line serves it: an MBAP frame has no CRC; ``stall`` on a sensor, which has no
motors).
"""

from __future__ import annotations

import difflib
import math
import random
from collections.abc import Callable, Iterable, Mapping
from typing import Any, NamedTuple

from rig.regmap import load_regmap
from rig.sim.faults import Faults


class FaultSpecError(ValueError):
    """A fault spec that cannot be applied (one line, naming the field)."""


class FaultSpec(NamedTuple):
    """A parsed spec: the ``unit`` and its checked ``fields`` (Faults attribute → value)."""

    unit: int
    fields: dict[str, Any]


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or isinstance(value, float) and not value.is_integer():
        raise FaultSpecError(f"must be {what}, not {value!r}")
    try:
        return int(value)
    except (TypeError, ValueError):
        raise FaultSpecError(f"must be {what}, not {value!r}") from None


def _ranged(lo: int, hi: int, what: str) -> Callable[[Any], int]:
    def check(value: Any) -> int:
        n = _int(value, what)
        if not lo <= n <= hi:
            raise FaultSpecError(f"must be {what}, not {n}")
        return n
    return check


def _real(lo: float, hi: float, what: str) -> Callable[[Any], float]:
    def check(value: Any) -> float:
        try:
            x = float(value) if not isinstance(value, bool) else math.nan
        except (TypeError, ValueError):
            x = math.nan
        if not lo <= x <= hi:  # NaN fails too
            raise FaultSpecError(f"must be {what}, not {value!r}")
        return x
    return check


def _motors(value: Any) -> set[str]:
    names = value.split(",") if isinstance(value, str) else value
    if not isinstance(names, Iterable):
        raise FaultSpecError(f"must be motor names, not {value!r}")
    motors = load_regmap().motors
    out = {str(n).strip() for n in names} - {"", "none"}
    for name in sorted(out):
        if name not in motors:
            close = difflib.get_close_matches(name, motors, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise FaultSpecError(f"unknown motor '{name}'{hint}; motors: {', '.join(motors)}")
    return out


_COUNT = _ranged(0, 2**31 - 1, "a count >= 0")
_FC = _ranged(1, 127, "a function code 1..127")
FIELDS: dict[str, Callable[[Any], Any]] = {
    "drop_replies": _COUNT, "drop_fc": _FC, "drop_requests": _COUNT,
    "delay_s": _real(0.0, 60.0, "a delay 0..60 [s]"), "delay_count": _COUNT,
    "corrupt_crc": _COUNT, "exception": _ranged(1, 255, "an exception code 1..255"),
    "exception_count": _COUNT, "exception_fc": _FC, "disconnect_after": _COUNT,
    "stall": _motors, "drop_rate": _real(0.0, 1.0, "a rate 0..1"),
    "drop_request_rate": _real(0.0, 1.0, "a rate 0..1"),
}
_UNIT = _ranged(1, 247, "a unit id 1..247")


def _unknown(name: str) -> FaultSpecError:
    close = difflib.get_close_matches(name, [*FIELDS, "unit"], n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return FaultSpecError(f"unknown fault '{name}'{hint}; faults: {', '.join(FIELDS)}")


def check_fields(values: Mapping[str, Any]) -> dict[str, Any]:
    """The fields of ``values`` checked and converted (numbers or text alike)."""
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name not in FIELDS:
            raise _unknown(name)
        try:
            out[name] = FIELDS[name](value)
        except FaultSpecError as exc:
            raise FaultSpecError(f"{name}: {exc}") from None
    if "exception" in out:
        out.setdefault("exception_count", 1)
    return out


def parse_fault(text: str) -> FaultSpec:
    """``"unit=N field=value ..."`` → :class:`FaultSpec`; FaultSpecError when unusable."""
    pairs: dict[str, str] = {}
    for word in text.split():
        name, eq, value = word.partition("=")
        if not eq or not name:
            raise FaultSpecError(f"'{word}' is not field=value")
        if name in pairs:
            raise FaultSpecError(f"'{name}' is given twice")
        pairs[name] = value
    if "unit" not in pairs:
        raise FaultSpecError("names no unit (unit=N)")
    try:
        unit = _UNIT(pairs.pop("unit"))
    except FaultSpecError as exc:
        raise FaultSpecError(f"unit: {exc}") from None
    if not pairs:
        raise FaultSpecError("sets no fault")
    return FaultSpec(unit, check_fields(pairs))


def apply_spec(faults: Faults, fields: Mapping[str, Any], *, seed: int = 0, unit: int = 0
               ) -> None:
    """Set checked ``fields`` on ``faults``; a ``drop_rate`` (``drop_request_rate``)
    (re)seeds its generator from ``seed`` and ``unit``, so a soak test loses the same replies
    (requests) on every run."""
    values = dict(fields)
    if "drop_rate" in values:
        values["rng"] = random.Random(f"{seed}/{unit}")
    if "drop_request_rate" in values:
        values["request_rng"] = random.Random(f"{seed}/{unit}/requests")
    faults.update(values)


def check_unit(unit: int, units: Iterable[int]) -> None:
    """FaultSpecError when ``unit`` is not one of the served ``units``."""
    served = sorted(units)
    if unit not in served:
        raise FaultSpecError(f"unit {unit} is not served (units {served})")


class Injector:
    """Faults on the served ``nodes`` (unit id → node): checked, then set, in one place.

    ``transports`` are the kinds of line that serve them ("rtu", "tcp"); ``seed`` seeds
    the rates. A node with a ``faults_changed()`` method (a firmware node) is told after each
    change, so it can pass node faults (``stall``) on."""

    def __init__(self, nodes: Mapping[int, Any], seed: int = 0,
                 transports: Iterable[str] = ("rtu", "tcp")) -> None:
        self.nodes, self.seed, self.transports = nodes, seed, frozenset(transports)

    def check(self, unit: int, values: Mapping[str, Any]) -> dict[str, Any]:
        """The checked fields of ``values`` for ``unit``; FaultSpecError when unusable."""
        check_unit(unit, self.nodes)
        fields = check_fields(values)
        if fields.get("corrupt_crc") and "rtu" not in self.transports:
            raise FaultSpecError("corrupt_crc: only an RTU line has a CRC to corrupt (Modbus "
                                 "TCP frames have none); serve --listen modbus-rtu:pty")
        if fields.get("stall") and not hasattr(self.nodes[unit], "motors"):
            raise FaultSpecError(f"stall: unit {unit} is a sensor, it has no motors to stall")
        return fields

    def set(self, unit: int, fields: Mapping[str, Any]) -> Faults:
        """Set fields already checked by :meth:`check`; the unit's faults."""
        node = self.nodes[unit]
        apply_spec(node.faults, fields, seed=self.seed, unit=unit)
        if hasattr(node, "faults_changed"):
            node.faults_changed()
        return node.faults

    def apply(self, unit: int, values: Mapping[str, Any]) -> Faults:
        """:meth:`check` then :meth:`set`: nothing changes when a field is bad."""
        return self.set(unit, self.check(unit, values))

    def reconnect(self, unit: int) -> Faults:
        """A node gone by ``disconnect_after`` answers again."""
        check_unit(unit, self.nodes)
        node = self.nodes[unit]
        node.faults.reconnect()
        return node.faults
