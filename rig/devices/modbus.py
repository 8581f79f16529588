"""Modbus RTU and TCP buses on pymodbus 3.16 clients (retries=0: the retry policy is ours).

pymodbus raises ``ModbusIOException`` when no valid reply came (a lost frame, a bad CRC, a
timeout) and ``ConnectionException`` when the port or socket is unusable; a Modbus exception
comes back as a response whose ``isError()`` is true (GUIDE §5). These become
:class:`DeviceTimeout`, :class:`BusError` and :class:`DeviceRefused`.

The RTU bus keeps the inter-frame silence t3.5 before each request (1.75 ms above 19200 baud)
and waits for a reply by blocking on the first byte rather than pymodbus's 1 ms polling.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.exceptions import ConnectionException, ModbusException, ModbusIOException

from rig.devices import BusUrl
from rig.devices.base import RegisterBus
from rig.errors import BusError, DeviceRefused, DeviceTimeout

logging.getLogger("pymodbus").setLevel(logging.CRITICAL)  # failures are reported by us

EXCEPTION_NAMES = {1: "illegal function", 2: "illegal data address", 3: "illegal data value",
                   4: "device failure", 5: "acknowledge", 6: "device busy"}


def gap_time(baud: int) -> float:
    """Modbus RTU inter-frame silence t3.5 [s] (fixed 1.75 ms above 19200 baud)."""
    return 1.75e-3 if baud > 19200 else 35.0 / baud


class _SerialClient(ModbusSerialClient):
    """pymodbus's serial client, waiting for a reply by a blocking read of its first byte."""

    last_rx = 0.0  # [s, monotonic] when reply bytes last arrived

    def recv(self, size: int | None) -> bytes:
        if size is not None or not self.socket:
            return super().recv(size)
        try:
            first = self.socket.read(1)
            if not first:
                return b""
            data = first + self.socket.read(self.socket.in_waiting)
            self.last_rx = time.monotonic()
            return data
        except OSError:
            self.close()
            raise ConnectionException(str(self)) from None


class _PymodbusBus(RegisterBus):
    client: ModbusSerialClient | ModbusTcpClient

    def _trace(self, sending: bool, data: bytes) -> bytes:
        if sending:
            self.stats.requests += 1
            self.stats.bytes_out += len(data)
        else:
            self.stats.bytes_in += len(data)
        return data

    def _before(self) -> None:
        """Hook before each request."""

    def _after(self) -> None:
        """Hook after each request."""

    def _call(self, what: str, unit: int, fc: int, fn: Callable[..., Any], *args: Any,
              **kw: Any) -> Any:
        self._before()
        try:
            resp = fn(*args, device_id=unit, **kw)
        except ModbusIOException as exc:
            self.stats.failures += 1
            raise DeviceTimeout(f"unit {unit}: no valid reply to {what} ({_short(exc)})",
                                device=self.name) from None
        except ConnectionException as exc:
            self.stats.failures += 1
            raise BusError(f"connection lost during {what} ({_short(exc)})",
                           device=self.name) from None
        except ModbusException as exc:
            self.stats.failures += 1
            raise DeviceTimeout(f"unit {unit}: bad reply to {what} ({_short(exc)})",
                                device=self.name) from None
        finally:
            self._after()
        got = int(getattr(resp, "function_code", fc)) & 0x7F
        if got != fc or getattr(resp, "dev_id", unit) not in (unit, 0):
            # a late reply to an earlier request (RTU has no transaction id): discard, retry
            self.stats.failures += 1
            raise DeviceTimeout(f"unit {unit}: reply to {what} was for function {got}",
                                device=self.name)
        if resp.isError():
            self.stats.failures += 1
            code = int(getattr(resp, "exception_code", 0))
            raise DeviceRefused(f"unit {unit}: {what} refused with exception {code} "
                                f"({EXCEPTION_NAMES.get(code, 'unknown')})",
                                device=self.name, code=code)
        return resp

    def read_holding(self, unit: int, address: int, count: int) -> list[int]:
        r = self._call(f"read of holding {address}..{address + count - 1}", unit, 3,
                       self.client.read_holding_registers, address, count=count)
        return _words(r, count, self.name, unit)

    def read_input(self, unit: int, address: int, count: int) -> list[int]:
        r = self._call(f"read of input {address}..{address + count - 1}", unit, 4,
                       self.client.read_input_registers, address, count=count)
        return _words(r, count, self.name, unit)

    def write_registers(self, unit: int, address: int, words: list[int]) -> None:
        self._call(f"write of holding {address}..{address + len(words) - 1}", unit, 16,
                   self.client.write_registers, address, list(words))

    def write_register(self, unit: int, address: int, word: int) -> None:
        self._call(f"write of holding {address}", unit, 6, self.client.write_register,
                   address, int(word))

    def close(self) -> None:
        self.client.close()


def _words(resp: Any, count: int, bus: str, unit: int) -> list[int]:
    regs = list(resp.registers)
    if len(regs) != count:
        raise DeviceTimeout(f"unit {unit}: reply carries {len(regs)} registers, asked {count}",
                            device=bus)
    return regs


def _short(exc: Exception) -> str:
    text = str(exc).replace("Modbus Error: ", "")
    return text.split(", continue")[0][:120]


class ModbusRtuBus(_PymodbusBus):
    """Modbus RTU master: ``modbus-rtu:/dev/ttyUSB0?baud=115200&timeout=0.2``."""

    def __init__(self, url: BusUrl) -> None:
        super().__init__(url)
        self.baud = int(url.options.get("baud", 115200))
        self.timeout = float(url.options.get("timeout", 0.2))
        self.gap = gap_time(self.baud)
        self.client = _SerialClient(url.target, baudrate=self.baud, timeout=self.timeout,
                                    retries=0, trace_packet=self._trace)
        self._last = self._sent = 0.0
        if not self.client.connect():
            raise BusError(f"cannot open serial port {url.target}", device=self.name)

    def _before(self) -> None:
        """Keep t3.5 of silence after the last byte on the line (ours or the reply's)."""
        wait = max(self._last, self.client.last_rx) + self.gap - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        self._sent = time.monotonic()

    def _after(self) -> None:
        if self.client.last_rx < self._sent:  # no reply (timeout): silence from now
            self._last = time.monotonic()

    def recover(self) -> None:
        sock = self.client.socket
        if sock is None:
            self.client.connect()
            return
        try:
            sock.reset_input_buffer()
        except OSError:
            self.client.close()


class ModbusTcpBus(_PymodbusBus):
    """Modbus TCP client: ``modbus-tcp:127.0.0.1:5020?timeout=0.5``."""

    def __init__(self, url: BusUrl) -> None:
        super().__init__(url)
        host, port = url.host_port
        self.timeout = float(url.options.get("timeout", 0.5))
        self.client = ModbusTcpClient(host, port=port, timeout=self.timeout, retries=0,
                                      reconnect_delay=0, trace_packet=self._trace)
        if not self.client.connect():
            raise BusError(f"cannot connect to {host}:{port}", device=self.name)

    def recover(self) -> None:
        if not self.client.connected:
            self.client.close()
            self.client.connect()
