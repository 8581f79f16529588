"""A simulated lux sensor on a Modbus line: the generic lux-sensor register map of
docs/registers.md, its value read from a callable (the simulated world's truth).

Input registers (FC04; holding registers and writes answer exception 02):

| address | name | format | unit |
|---|---|---|---|
| 0–1 | `lux_f32` | float32, high word first | lx |
| 2–3 | `lux_f32_swapped` | float32, low word first | lx |
| 4–5 | `lux_u32` | u32, high word first | 0.01 lx |
| 6 | `lux_u16` | u16 (saturates at 65535) | lx |
| 7 | `status` | bit 0 saturated, bit 1 sensor fault | — |
| 8 | `device_id` | u16, 0x4C58 ("LX") | — |
| 9 | `map_version` | u16, 1 | — |

The sensor saturates at ``max_lux``: every value is clipped there and status bit 0 is set.
It obeys the same injected :class:`rig.sim.faults.Faults` as a lamp node (silent, slow,
exceptions), through the same servers (rig/sim/rtu.py, rig/sim/tcp.py, rig/devices/sim.py).
"""

from __future__ import annotations

import math
import struct
import threading
from collections.abc import Callable

from rig.sim.faults import Faults
from rig.sim.node import ModbusException

DEVICE_ID = 0x4C58
MAP_VERSION = 1
N_INPUT = 10
STATUS_SATURATED, STATUS_FAULT = 1, 2


def sensor_words(lux: float, max_lux: float, fault: bool = False) -> list[int]:
    """The ten input registers for an illuminance ``lux`` [lx] (see the module table)."""
    sat = lux >= max_lux
    v = min(max(lux, 0.0), max_lux) if math.isfinite(lux) else max_lux
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    u32 = min(round(v * 100), 0xFFFFFFFF)
    return [hi, lo, lo, hi, u32 >> 16, u32 & 0xFFFF, min(round(v), 0xFFFF),
            (STATUS_SATURATED if sat else 0) | (STATUS_FAULT if fault else 0), DEVICE_ID,
            MAP_VERSION]


class SensorNode:
    """One simulated lux sensor with Modbus unit id ``unit``; ``lux()`` gives what it sees
    [lx] at the moment of each read."""

    def __init__(self, unit: int, lux: Callable[[], float], max_lux: float) -> None:
        self.unit, self._lux, self.max_lux = unit, lux, float(max_lux)
        self.faults = Faults()
        self.lock = threading.RLock()
        self.reads = 0
        self.fault = False  # a broken sensor element: status bit 1, value 0

    def frame_received(self) -> None:
        """A frame for this unit arrived (a sensor has no watchdog)."""

    def read_input(self, address: int, count: int) -> list[int]:
        if not 1 <= count <= 125:
            raise ModbusException(3)
        if address < 0 or address + count > N_INPUT:
            raise ModbusException(2)
        with self.lock:
            self.reads += 1
            lux = 0.0 if self.fault else float(self._lux())
            return sensor_words(lux, self.max_lux, self.fault)[address:address + count]

    def read_holding(self, address: int, count: int) -> list[int]:
        raise ModbusException(2)

    def write_holding(self, address: int, words: list[int]) -> None:
        raise ModbusException(2)
