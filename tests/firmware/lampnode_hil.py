"""Helpers for hardware-in-the-loop tests against the firmware simulator.

Each ``lampnode-sim`` process is the real firmware core (firmware/src) running on a
pseudo-terminal; the tests talk to it with an independent Modbus RTU client (pymodbus),
exactly as a controller would talk to a lamp node on an RS-485 line. The register names,
bits and defaults come from rig/registers.json, not from the C code.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient
from pymodbus.exceptions import ModbusIOException

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "firmware" / "build" / "lampnode-sim"
REGISTERS = json.loads((REPO / "rig" / "registers.json").read_text())

HR = {r["name"]: r["address"] for r in REGISTERS["holding"]}
IR = {r["name"]: r["address"] for r in REGISTERS["input"]}
STATUS = {k: 1 << v for k, v in REGISTERS["status_bits"].items()}
FAULT = {k: 1 << v for k, v in REGISTERS["fault_bits"].items()}
MOTORS = REGISTERS["motors"]

REPLY_TIMEOUT = 1.0  # s, for requests that are answered
SILENCE_TIMEOUT = 0.3  # s, for requests that must not be


def s16(v: int) -> int:
    return v - 65536 if v >= 32768 else v


def u16(v: int) -> int:
    return v & 0xFFFF


class Sim:
    """One running simulator: its pty path, stdin control channel and a Modbus client."""

    def __init__(self, *args: str, unit: int = 1, pass_unit: bool = True) -> None:
        """Start ``lampnode-sim --unit UNIT ARGS``; with pass_unit=False no --unit is given
        (the node then uses its persisted unit id) and ``unit`` is only whom we address."""
        self.unit = unit
        self.exit_code: int | None = None
        self.args = [str(SIM), *(["--unit", str(unit)] if pass_unit else []), *args]
        # The Debug build has ASan; the firmware allocates nothing, and LeakSanitizer's exit-time
        # check can fail spuriously where ptrace is restricted, so it is off for the simulator.
        env = dict(os.environ)
        env["ASAN_OPTIONS"] = ":".join(filter(None, [env.get("ASAN_OPTIONS"), "detect_leaks=0"]))
        self.proc = subprocess.Popen(
            self.args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, bufsize=1, env=env,
        )
        first = self._readline(5.0)
        if not first.startswith("PTY "):
            self.proc.kill()
            raise RuntimeError(f"lampnode-sim said {first!r}, stderr: {self.proc.stderr.read()}")
        self.path = first.split(maxsplit=1)[1].strip()
        # A generous timeout: on a loaded CI machine a process can wait 200 ms for a CPU.
        self.client = self.new_client(REPLY_TIMEOUT)
        assert self.client.connect(), f"cannot open {self.path}"

    def new_client(self, timeout: float) -> ModbusSerialClient:
        return ModbusSerialClient(
            port=self.path, framer=FramerType.RTU, baudrate=115200, timeout=timeout, retries=0
        )

    def assert_silent(self, fn_name: str, *args, **kw) -> None:
        """Call a client method that must get no reply at all (e.g. a foreign unit id), on a
        short-timeout client: no reply will come, so waiting long would only waste time."""
        self.client.close()  # the port is opened exclusively
        quick = self.new_client(SILENCE_TIMEOUT)
        assert quick.connect()
        try:
            with pytest.raises(ModbusIOException):
                getattr(quick, fn_name)(*args, **kw)
        finally:
            quick.close()
            assert self.client.connect()

    def _readline(self, timeout: float) -> str:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            raise TimeoutError(f"no output from {self.args}")
        return self.proc.stdout.readline()

    def control(self, line: str) -> str:
        """Send one control command (drop/stall/unstall/push/status) and return the reply."""
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self._readline(2.0).strip()

    # --- register helpers (raise on a Modbus exception) -------------------------------------
    def hr(self, name: str, count: int = 1) -> list[int]:
        r = self.client.read_holding_registers(HR[name], count=count, device_id=self.unit)
        assert not r.isError(), r
        return r.registers

    def ir(self, name: str, count: int = 1) -> list[int]:
        r = self.client.read_input_registers(IR[name], count=count, device_id=self.unit)
        assert not r.isError(), r
        return r.registers

    def write(self, name: str, *values: int) -> None:
        vals = [u16(v) for v in values]
        if len(vals) == 1:
            r = self.client.write_register(HR[name], vals[0], device_id=self.unit)
        else:
            r = self.client.write_registers(HR[name], vals, device_id=self.unit)
        assert not r.isError(), r

    def status(self) -> int:
        return self.ir("status")[0]

    def positions(self) -> list[int]:
        return [s16(v) for v in self.ir("door_x_min_pos", 5)]

    def wait_until(self, cond: Callable[[], bool], timeout: float, what: str) -> float:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if cond():
                return time.monotonic() - t0
            time.sleep(0.02)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def wait_still(self, timeout: float = 5.0) -> float:
        return self.wait_until(lambda: not self.status() & STATUS["moving"], timeout,
                               "motors to stop")

    def fast_motion(self) -> None:
        """Quick moves for tests: 30000 steps/s, 60000 steps/s^2 (18000 steps in 1.1 s)."""
        self.write("motor_speed", 30000, 60000)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Stop the process with a signal (no-op if already stopped); returns its exit code."""
        if self.exit_code is not None:
            return self.exit_code
        self.client.close()
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                raise AssertionError("lampnode-sim did not exit on signal") from None
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            f.close()
        self.exit_code = self.proc.returncode
        return self.exit_code
