"""The device contract, in the style of python-can's ``BusABC``: small abstract buses that a
backend implements, opened by URL (see :mod:`rig.devices`).

- :class:`RegisterBus` — a Modbus master: read holding/input registers, write registers.
  Failures raise :class:`rig.errors.DeviceTimeout` (no valid reply: lost frame, bad CRC,
  timeout), :class:`rig.errors.DeviceRefused` (a Modbus exception, with its code) or
  :class:`rig.errors.BusError` (port/connection unusable). No backend retries by itself;
  retry policy lives in :mod:`rig.apply`.
- :class:`DmxBus` — a DMX512 universe: stage channel values, then ``flush()`` sends them.

Every bus counts its traffic in :attr:`stats` (requests, bytes out/in) for benchmarks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from rig.devices import BusUrl
from rig.errors import DeviceError


@dataclass
class WireStats:
    """Traffic on one bus: request frames, bytes sent [B], bytes received [B], failures."""

    requests: int = 0
    bytes_out: int = 0
    bytes_in: int = 0
    failures: int = 0


class Bus(ABC):
    """A bus opened from a URL; a context manager that closes it."""

    kind: str = ""

    def __init__(self, url: BusUrl) -> None:
        self.url = url
        self.stats = WireStats()

    @property
    def name(self) -> str:
        return self.url.text

    @abstractmethod
    def close(self) -> None:
        """Release the port or connection (idempotent)."""

    def flush(self) -> None:
        """Make committed values take effect now (DMX: send a frame). Default: nothing."""
        return None

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RegisterBus(Bus):
    """A Modbus master on one line or connection, addressing units 1..247."""

    kind = "modbus"

    @abstractmethod
    def read_holding(self, unit: int, address: int, count: int) -> list[int]:
        """Read ``count`` holding registers (FC03) from ``address``: 16-bit words."""

    @abstractmethod
    def read_input(self, unit: int, address: int, count: int) -> list[int]:
        """Read ``count`` input registers (FC04) from ``address``: 16-bit words."""

    @abstractmethod
    def write_registers(self, unit: int, address: int, words: list[int]) -> None:
        """Write contiguous holding registers in one request (FC16)."""

    @abstractmethod
    def write_register(self, unit: int, address: int, word: int) -> None:
        """Write one holding register (FC06)."""

    def recover(self) -> None:
        """Called by the retry loop after a failure, before the next try: drop stale input,
        reconnect if needed. Default: nothing."""

    def recover_quietly(self) -> None:
        """:meth:`recover`, best effort: a bus that cannot recover is left for the next try
        to report."""
        try:
            self.recover()
        except DeviceError:
            pass


class DmxBus(Bus):
    """A DMX512 universe behind a widget. Channels are 1-based, values 0..255."""

    kind = "dmx"

    def __init__(self, url: BusUrl) -> None:
        super().__init__(url)
        self.staged = bytearray(512)
        self.live = bytearray(512)

    def stage(self, channel: int, values: bytes) -> None:
        """Stage ``values`` from ``channel`` on; nothing is sent until commit + flush."""
        if channel < 1 or channel - 1 + len(values) > 512:
            raise ValueError(f"DMX channels {channel}..{channel + len(values) - 1} "
                             "lie outside 1..512")
        self.staged[channel - 1:channel - 1 + len(values)] = values

    def commit(self, channel: int, count: int) -> None:
        """Copy staged channels ``channel..channel+count-1`` to the live universe."""
        self.live[channel - 1:channel - 1 + count] = self.staged[channel - 1:channel - 1 + count]

    def sent(self, channel: int, count: int) -> bytes:
        """The live values of these channels (what the widget is sending)."""
        return bytes(self.live[channel - 1:channel - 1 + count])
