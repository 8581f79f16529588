"""The in-process simulated rig (``sim`` or ``sim?speed=10``): simulated lamp nodes
(:class:`rig.sim.node.LampNode`, real dynamics, fault injection) and a DMX universe, called
directly instead of over a wire. It is what `rig run` drives by default, so the main job works
on any machine; tests of the protocol stacks use the pty and TCP simulators instead.

Nodes live in :data:`SIM_LINES` keyed by the line (the bus URL of the config that the sim
stands in for), so a later bus on the same line in the same process finds the same nodes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rig.devices import BusUrl
from rig.devices.base import DmxBus, RegisterBus
from rig.errors import DeviceRefused, DeviceTimeout
from rig.sim.node import LampNode, ModbusException


class SimUniverse:
    """What the simulated DMX receivers on one line got: the last frame's ``channels``
    (512 values), the number of ``frames`` sent to them (traffic, for tests), and the
    simulated ``fixtures`` (lamp → :class:`rig.fixture_motion.SimFixture`) whose motors
    follow those frames at their slew rates."""

    def __init__(self) -> None:
        self.channels = bytearray(512)
        self.frames = 0
        self.fixtures: dict[str, Any] = {}


#: line → {unit: node}; line → DMX universe (the simulated receivers' view)
SIM_LINES: dict[str, dict[int, LampNode]] = {}
SIM_UNIVERSES: dict[str, SimUniverse] = {}


def reset_sim() -> None:
    """Forget every simulated node and universe (a power cycle of the simulated rig)."""
    SIM_LINES.clear()
    SIM_UNIVERSES.clear()


class SimModbusBus(RegisterBus):
    """Register access to simulated nodes; a unit that does not exist yet is created."""

    def __init__(self, url: BusUrl, line: str | None = None) -> None:
        super().__init__(url)
        self.line = line or url.text
        self.speed = float(url.options.get("speed", 1.0))
        self.nodes = SIM_LINES.setdefault(self.line, {})

    def node(self, unit: int) -> LampNode:
        if unit not in self.nodes:
            self.nodes[unit] = LampNode(unit, time_scale=self.speed)
        return self.nodes[unit]

    def _do(self, unit: int, fc: int, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        node = self.node(unit)
        self.stats.requests += 1
        verdict = node.faults.on_request(fc)
        if verdict == "silent":
            self.stats.failures += 1
            raise DeviceTimeout(f"unit {unit}: no reply to {what}", device=self.name)
        node.frame_received()
        if verdict == "exception":
            code = node.faults.exception or 4
            self.stats.failures += 1
            raise DeviceRefused(f"unit {unit}: {what} refused with exception {code}",
                                device=self.name, code=code)
        try:
            out = fn(*args)
        except ModbusException as exc:
            self.stats.failures += 1
            raise DeviceRefused(f"unit {unit}: {what} refused with exception {exc.code}",
                                device=self.name, code=exc.code) from None
        if node.faults.on_reply() != "send" or node.faults.reply_delay() > 0.05:
            self.stats.failures += 1
            raise DeviceTimeout(f"unit {unit}: no valid reply to {what}", device=self.name)
        return out

    def read_holding(self, unit: int, address: int, count: int) -> list[int]:
        return self._do(unit, 3, f"read of holding {address}", self.node(unit).read_holding,
                        address, count)

    def read_input(self, unit: int, address: int, count: int) -> list[int]:
        return self._do(unit, 4, f"read of input {address}", self.node(unit).read_input,
                        address, count)

    def write_registers(self, unit: int, address: int, words: list[int]) -> None:
        self._do(unit, 16, f"write of holding {address}", self.node(unit).write_holding,
                 address, list(words))

    def write_register(self, unit: int, address: int, word: int) -> None:
        self._do(unit, 6, f"write of holding {address}", self.node(unit).write_holding,
                 address, [int(word)])

    def close(self) -> None:
        pass


class SimDmxBus(DmxBus):
    """A DMX universe received by simulated dimmers (they follow each frame at once) and
    simulated fixtures (their motors move at the patch's slew rates, ``speed`` ×)."""

    def __init__(self, url: BusUrl, line: str | None = None) -> None:
        super().__init__(url)
        self.line = line or url.text
        self.speed = float(url.options.get("speed", 1.0))
        self.received = SIM_UNIVERSES.setdefault(self.line, SimUniverse())

    def attach(self, patch: Any) -> Any:
        """The simulated fixture of a patched fixture lamp on this universe (created at
        the universe's present state, or at the staged one before any frame: power-on)."""
        from rig.fixture_motion import SimFixture

        fx = self.received.fixtures.get(patch.lamp)
        if fx is None:
            fx = SimFixture(patch, speed=self.speed)
            fx.place(bytes(self.received.channels if self.received.frames else self.live))
            self.received.fixtures[patch.lamp] = fx
        return fx

    def fixture(self, lamp: str) -> Any:
        """The simulated fixture of ``lamp``, or None."""
        return self.received.fixtures.get(lamp)

    def flush(self) -> None:
        self.received.channels[:] = self.live
        self.received.frames += 1
        for fx in self.received.fixtures.values():
            fx.receive(bytes(self.live))
        self.stats.requests += 1
        self.stats.bytes_out += 518

    def close(self) -> None:
        pass
