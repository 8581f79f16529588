"""One lamp as the apply sequence sees it, on top of a bus: identify, stage (with read-back),
commit, poll. :class:`NodeLamp` is a Modbus lamp node (rig/registers.json); :class:`DmxLamp`
a DMX dimmer (level, optional zoom; 16-bit channels are coarse then fine).

Every method is one or two idempotent requests, so the caller may retry any of them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from rig.devices.base import DmxBus, RegisterBus
from rig.errors import DeviceError
from rig.patch import MOTORS, LampPatch
from rig.regmap import RegisterMap, decode, encode, load_regmap

#: staged block written in one FC16: level_sp, the five motor setpoints, fade, speed, accel
STAGE_NAMES = ("level_sp",) + tuple(f"{m}_sp" for m in MOTORS) + (
    "fade_ms", "motor_speed", "motor_accel")


@dataclass(frozen=True)
class Poll:
    """What a device reports: ``values`` (device units, as commanded keys), ``targets``,
    ``commit_seq``, ``busy`` (moving or fading), ``faults`` (names), ``status`` (names)."""

    values: dict[str, int]
    targets: dict[str, int]
    commit_seq: int | None
    busy: bool
    faults: tuple[str, ...] = ()
    status: tuple[str, ...] = ()


class NodeLamp:
    """A lamp node (Modbus unit ``patch.unit``) on ``bus``."""

    def __init__(self, patch: LampPatch, bus: RegisterBus, regmap: RegisterMap | None = None
                 ) -> None:
        self.patch, self.bus = patch, bus
        self.rm = regmap or load_regmap()
        self.unit = int(patch.unit)
        self.name = patch.lamp
        self.travel: dict[str, tuple[int, int]] = {}
        self.active: dict[str, int] = {}  # the committed targets found at identify
        self.commit_seq = 0
        self.faults: tuple[str, ...] = ()
        a = [self.rm.h(n) for n in STAGE_NAMES]
        if a != list(range(a[0], a[0] + len(a))):
            raise RuntimeError("register map: the staged setpoints are not contiguous")
        self.stage_at = a[0]

    def identify(self) -> None:
        """Read identity, state and travel limits; refuse a device that is not a lamp node."""
        rm = self.rm
        words = self.bus.read_input(self.unit, 0, rm.n_input)
        iv = {r.name: decode(words[r.address], r.type) for r in rm.input.values()}
        if iv["device_id"] != rm.device_id or iv["regmap_version"] != rm.version:
            raise DeviceError(f"unit {self.unit} is not a lampnode with register map "
                              f"v{rm.version} (device_id {iv['device_id']}, map "
                              f"v{iv['regmap_version']})", device=self.name)
        self.commit_seq = iv["commit_seq"]
        self.faults = tuple(rm.fault_names(iv["faults"]))
        self.active = {"level": iv["level_target"], **{m: iv[f"{m}_target"] for m in MOTORS}}
        lo = rm.h("door_x_min_lo")
        hw = self.bus.read_holding(self.unit, lo, rm.h("cone_hi") - lo + 1)
        for m in MOTORS:
            a, b = rm.h(f"{m}_lo") - lo, rm.h(f"{m}_hi") - lo
            self.travel[m] = (decode(hw[a], "s16"), decode(hw[b], "s16"))

    def clear_faults(self) -> None:
        self.bus.write_register(self.unit, self.rm.h("control"), 2)

    def stage_words(self, values: dict[str, int], fade_ms: int, speed: int, accel: int
                    ) -> list[int]:
        named = {"level_sp": values["level"], "fade_ms": fade_ms, "motor_speed": speed,
                 "motor_accel": accel, **{f"{m}_sp": values[m] for m in MOTORS}}
        return [encode(named[n], self.rm.holding[n].type) for n in STAGE_NAMES]

    def stage(self, words: list[int]) -> None:
        """Write the staged block in one request and verify it by reading it back."""
        self.bus.write_registers(self.unit, self.stage_at, words)
        back = self.bus.read_holding(self.unit, self.stage_at, len(words))
        if back != words:
            raise DeviceError(f"staged registers read back {back}, wrote {words}",
                              device=self.name)

    def commit(self, seq: int) -> None:
        self.bus.write_register(self.unit, self.rm.h("commit"), seq)

    def poll(self) -> Poll:
        rm = self.rm
        a0 = rm.i("status")
        words = self.bus.read_input(self.unit, a0, rm.n_input - a0)
        iv = {r.name: decode(words[r.address - a0], r.type)
              for r in rm.input.values() if r.address >= a0}
        values = {"level": iv["level_out"], **{m: iv[f"{m}_pos"] for m in MOTORS}}
        targets = {"level": iv["level_target"], **{m: iv[f"{m}_target"] for m in MOTORS}}
        st = rm.status_names(iv["status"])
        faults = rm.fault_names(iv["faults"])
        stalled = {f[len("stall_"):] for f in faults if f.startswith("stall_")}
        busy = "moving" in st or "fading" in st or any(
            values[k] != targets[k] for k in values if k not in stalled)
        return Poll(values=values, targets=targets, commit_seq=iv["commit_seq"], busy=busy,
                    faults=tuple(faults), status=tuple(st))


class DmxLamp:
    """A DMX dimmer at channel ``patch.dmx``: level (and zoom) channels, 8 or 16 bit, or a
    fixture lamp (rig.dmx_fixture). DMX has no read-back: a moving fixture is "busy" while
    its simulated receiver's motors move (``sim``, :class:`rig.fixture_motion.SimFixture`)
    or, on a real bus, until ``moving_until`` (the travel time estimated at commit)."""

    def __init__(self, patch: LampPatch, bus: DmxBus) -> None:
        self.patch, self.bus, self.name = patch, bus, patch.lamp
        self.start, self.count = patch.first_channel, patch.footprint
        self.commit_seq = 0
        self.faults: tuple[str, ...] = ()
        self._values: dict[str, int] = {}
        attach = getattr(bus, "attach", None)
        self.sim = attach(patch) if attach is not None and patch.fixture is not None else None
        self.moving_until = 0.0  # [s, time.monotonic()] estimated end of motion

    def identify(self) -> None:
        """DMX is one-way: nothing to ask."""

    def clear_faults(self) -> None:
        pass

    def channel_bytes(self, values: dict[str, int]) -> bytes:
        if self.patch.fixture is not None:
            return self.patch.fixture.data(values)
        out = b""
        for key in ("level", "zoom"):
            if key in values:
                v = values[key]
                out += bytes([v]) if self.patch.bits == 8 else bytes([v >> 8, v & 0xFF])
        return out

    def stage(self, data: bytes) -> None:
        self.bus.stage(self.start, data)
        if bytes(self.bus.staged[self.start - 1:self.start - 1 + len(data)]) != data:
            raise DeviceError("staged DMX channels differ from what was written",
                              device=self.name)

    def commit(self, seq: int) -> None:
        self.bus.commit(self.start, self.count)
        self.commit_seq = seq

    def poll(self) -> Poll:
        """The values being sent (DMX has no read-back); a simulated fixture's motor slots
        where its motors are."""
        raw = self.bus.sent(self.start, self.count)
        if self.patch.fixture is not None:
            sent = self.patch.fixture.values(raw)
            if self.sim is not None:
                busy = self.sim.moving
                return Poll(values=self.patch.fixture.at_angles(sent, self.sim.reached()),
                            targets=sent, commit_seq=self.commit_seq, busy=busy)
            return Poll(values=sent, targets=dict(sent), commit_seq=self.commit_seq,
                        busy=time.monotonic() < self.moving_until)
        w = self.patch.width
        vals = [int.from_bytes(raw[i:i + w], "big") for i in range(0, len(raw), w)]
        values = dict(zip(("level", "zoom"), vals, strict=False))
        return Poll(values=values, targets=dict(values), commit_seq=self.commit_seq,
                    busy=False)
