"""A simulated lamp node: the register map of rig/registers.json with the dynamics behind it.

Motors follow a trapezoidal velocity profile (cruise ``motor_speed`` [steps/s], acceleration
``motor_accel`` [steps/s²]) within their travel limits; the dimmer fades linearly over
``fade_ms`` [ms]; measured positions and levels are reported in the input registers; a
stalled motor latches its fault bit. Setpoints are staged and take effect together when a
sequence number is written to ``commit``. Time may run faster than the wall clock
(``time_scale``) so tests of long moves stay short.

Semantics that the firmware shares (see docs/registers.md):
- a write whose value lies outside a register's [min, max], or that would leave a motor's
  travel limits inverted (lo > hi), answers exception 03 and changes nothing (a
  write-multiple is all or nothing, acted on in address order); addresses past the table
  answer 02;
- commit clamps each setpoint to its travel limits and latches ``setpoint_clamped`` if it had to;
- a stalled motor stops where it is and latches its stall bit; its target stays, and status
  ``moving`` no longer counts it (as the firmware does);
- ``control`` bits act when written and read back 0.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from rig.regmap import RegisterMap, decode, encode, load_regmap
from rig.sim.faults import Faults

FW_VERSION = 0x0100  # the simulator reports itself as firmware 1.0
STALL_DETECT_S = 0.02  # [s] of commanded motion without progress before a stall latches


class ModbusException(Exception):
    """A Modbus exception response (``code`` 1..11) from a simulated node."""

    def __init__(self, code: int) -> None:
        super().__init__(f"Modbus exception {code}")
        self.code = code


class LampNode:
    """One simulated lamp node with Modbus unit id ``unit``."""

    def __init__(self, unit: int = 1, *, time_scale: float = 1.0,
                 clock: Callable[[], float] = time.monotonic,
                 regmap: RegisterMap | None = None, serial: int | None = None) -> None:
        self.rm = rm = regmap or load_regmap()
        self.unit, self.time_scale, self._clock = unit, float(time_scale), clock
        self.serial = serial if serial is not None else 0x10000 + unit
        self.faults = Faults()
        self.lock = threading.RLock()
        self.hold = [0] * rm.n_holding
        for r in rm.holding.values():
            self.hold[r.address] = encode(r.default, r.type)
        self.hold[rm.h("unit_id")] = unit
        self.motors = rm.motors
        self.pos = {m: float(self._sp(m)) for m in self.motors}
        self.vel = dict.fromkeys(self.motors, 0.0)
        self.target = {m: self._sp(m) for m in self.motors}
        self.stall_since: dict[str, float] = {}
        self.level_target = self.hold[rm.h("level_sp")]
        self.level_from, self.level_now = float(self.level_target), float(self.level_target)
        self.fade_t0, self.fade_len = 0.0, 0.0
        self.faults_bits = 0
        self.homed, self.watchdog_tripped = True, False
        self.commit_seq = 0
        self.t = self.now()
        self.last_frame = self.t
        self.writes = 0  # accepted write requests (for tests)

    # -- time -------------------------------------------------------------------------
    def now(self) -> float:
        """Node time [s] (wall clock × time_scale)."""
        return self._clock() * self.time_scale

    def _sp(self, motor: str) -> int:
        r = self.rm.holding[f"{motor}_sp"]
        return decode(self.hold[r.address], r.type)

    def _get(self, name: str) -> int:
        r = self.rm.holding[name]
        return decode(self.hold[r.address], r.type)

    def _limits(self, motor: str) -> tuple[int, int]:
        if motor == "cone":
            return self._get("cone_lo"), self._get("cone_hi")
        return self._get(f"{motor}_lo"), self._get(f"{motor}_hi")

    # -- dynamics ---------------------------------------------------------------------
    def update(self) -> None:
        """Advance motors, fade and watchdog to the present."""
        with self.lock:
            now = self.now()
            dt = now - self.t
            if dt <= 0:
                return
            wd = self._get("watchdog_ms")
            if wd and not self.watchdog_tripped and now - self.last_frame > wd / 1000.0:
                self._trip_watchdog(self.last_frame + wd / 1000.0)
            self._move(dt, now)
            self.t = now
            if self.fade_len <= 0 or now >= self.fade_t0 + self.fade_len:
                self.level_now = float(self.level_target)
            else:
                f = (now - self.fade_t0) / self.fade_len
                self.level_now = self.level_from + f * (self.level_target - self.level_from)

    def _move(self, dt: float, now: float) -> None:
        vmax = max(1.0, float(self._get("motor_speed")))
        acc = max(1.0, float(self._get("motor_accel")))
        n = max(1, min(4000, math.ceil(dt / 0.0005)))
        h = dt / n
        for m in self.motors:
            tgt = float(self.target[m])
            if self.pos[m] == tgt and self.vel[m] == 0.0:
                continue
            if self._stalled(m):  # stopped until its fault is cleared
                self.vel[m] = 0.0
                continue
            if m in self.faults.stall:
                self.vel[m] = 0.0
                t0 = self.stall_since.setdefault(m, now - dt)
                if now - t0 >= STALL_DETECT_S:  # latch; the target stays (as the firmware)
                    self.faults_bits |= 1 << self.rm.fault_bits[f"stall_{m}"]
                continue
            p, v = self.pos[m], self.vel[m]
            for _ in range(n):
                d = tgt - p
                if abs(d) <= 0.5 and abs(v) <= acc * h:
                    p, v = tgt, 0.0
                    break
                s = 1.0 if d > 0 else -1.0
                if v * s < 0 or v * v / (2 * acc) >= abs(d):
                    v = v - acc * h if v > 0 else v + acc * h  # brake toward rest
                else:
                    v = s * min(vmax, abs(v) + acc * h)
                p += v * h
                if (tgt - p) * s < 0:
                    p, v = tgt, 0.0
                    break
            self.pos[m], self.vel[m] = p, v

    def _stalled(self, motor: str) -> bool:
        return bool(self.faults_bits >> self.rm.fault_bits[f"stall_{motor}"] & 1)

    def _trip_watchdog(self, when: float) -> None:
        self.watchdog_tripped = True
        self._set_level_target(self._get("safe_level"), when)
        for m in self.motors:
            self.target[m] = round(self.pos[m])
            self.vel[m] = 0.0

    def _set_level_target(self, value: int, when: float) -> None:
        self.level_from = self.level_now
        self.level_target = value
        self.fade_t0 = when
        self.fade_len = self._get("fade_ms") / 1000.0

    # -- register access --------------------------------------------------------------
    def frame_received(self) -> None:
        """A valid frame addressed to this node arrived (feeds the watchdog)."""
        with self.lock:
            self.update()
            self.last_frame = self.now()

    def read_holding(self, address: int, count: int) -> list[int]:
        with self.lock:
            self._check(address, count, self.rm.n_holding, 125)
            return list(self.hold[address:address + count])

    def read_input(self, address: int, count: int) -> list[int]:
        with self.lock:
            self._check(address, count, self.rm.n_input, 125)
            self.update()
            return self._inputs()[address:address + count]

    def write_holding(self, address: int, words: list[int]) -> None:
        """Write-multiple (or single) holding registers: all or nothing."""
        with self.lock:
            self._check(address, len(words), self.rm.n_holding, 123)
            for k, w in enumerate(words):
                r = self.rm.holding_at(address + k)
                v = decode(w, r.type)
                if not r.min <= v <= r.max:
                    raise ModbusException(3)
            self._check_limits_ordered(address, words)
            self.update()
            for k, w in enumerate(words):  # in address order, as the firmware acts on them
                a = address + k
                if a == self.rm.h("control"):
                    self._control(w)
                    continue
                self.hold[a] = w & 0xFFFF
                if a == self.rm.h("commit"):
                    self._commit(w)
            self.writes += 1

    def _check_limits_ordered(self, address: int, words: list[int]) -> None:
        """Exception 03 if the write would leave some motor with lo > hi (judged on the
        values after the whole request, so a window can move in one write-multiple)."""
        after = list(self.hold)
        after[address:address + len(words)] = words
        for m in self.motors:
            lo, hi = (self.rm.holding[f"{m}_{end}"] for end in ("lo", "hi"))
            if decode(after[lo.address], lo.type) > decode(after[hi.address], hi.type):
                raise ModbusException(3)

    def _check(self, address: int, count: int, size: int, max_count: int) -> None:
        if not 1 <= count <= max_count:
            raise ModbusException(3)
        if address < 0 or address + count > size:
            raise ModbusException(2)

    def _commit(self, seq: int) -> None:
        now = self.now()
        clamped = False
        for m in self.motors:
            lo, hi = self._limits(m)
            sp = self._sp(m)
            tgt = min(max(sp, lo), hi)
            clamped |= tgt != sp
            if tgt != self.target[m]:
                self.stall_since.pop(m, None)
            self.target[m] = tgt
        if clamped:
            self.faults_bits |= 1 << self.rm.fault_bits["setpoint_clamped"]
        self._set_level_target(self._get("level_sp"), now)
        self.watchdog_tripped = False
        self.commit_seq = seq

    def _control(self, bits: int) -> None:
        if bits & 1:  # home: the simulated motors know where they are
            self.homed = True
        if bits & 2:
            self.faults_bits = 0
            self.stall_since.clear()
        if bits & 8:  # stop
            for m in self.motors:
                self.target[m] = round(self.pos[m])
                self.pos[m] = float(self.target[m])
                self.vel[m] = 0.0

    def _inputs(self) -> list[int]:
        rm = self.rm
        moving = any(self.pos[m] != self.target[m] and not self._stalled(m)
                     for m in self.motors)
        fading = self.level_now != self.level_target
        st = rm.status_bits
        status = (moving << st["moving"] | fading << st["fading"] | self.homed << st["homed"]
                  | self.watchdog_tripped << st["watchdog_tripped"]
                  | bool(self.faults_bits) << st["fault"])
        vals = {"device_id": rm.device_id, "fw_version": FW_VERSION,
                "regmap_version": rm.version, "serial_hi": self.serial >> 16 & 0xFFFF,
                "serial_lo": self.serial & 0xFFFF, "status": status, "faults": self.faults_bits,
                "level_out": round(self.level_now), "commit_seq": self.commit_seq,
                "level_target": self.level_target}
        for m in self.motors:
            vals[f"{m}_pos"] = round(self.pos[m])
            vals[f"{m}_target"] = self.target[m]
        out = [0] * rm.n_input
        for name, r in rm.input.items():
            out[r.address] = encode(vals[name], r.type)
        return out

    # -- for tests and reports ----------------------------------------------------------
    def state(self) -> dict[str, int]:
        """Measured values by input-register name (decoded)."""
        words = self.read_input(0, self.rm.n_input)
        return {r.name: decode(words[r.address], r.type) for r in self.rm.input.values()}
