"""Helpers for hardware-in-the-loop tests against the firmware, on the host or on the MCU.

Two kinds of node, one interface:
  ``host``  firmware/build/lampnode-sim: the real firmware core (firmware/src) on a
            pseudo-terminal, in real time;
  ``mcu``   scripts/mcu-sim: the same core with the STM32F405 port (firmware/port/stm32f4),
            cross-compiled (firmware/build-mcu/lampnode.elf) and run in qemu-system-arm,
            its USART1 bridged to a pseudo-terminal, in QEMU's virtual time.
The tests talk to either with an independent Modbus RTU client (pymodbus), exactly as a
controller would talk to a lamp node on an RS-485 line. The register names, bits and defaults
come from rig/registers.json, not from the C code.

Time on the MCU is the emulator's virtual time, which a busy host slows down (QEMU gets less
CPU, its guest runs fewer instructions per second): with the suite and two busy loops beside
it, 1 s of wall time was 0.02 to 0.33 s of node time, so no fixed factor of wall time is a safe
wait. So on the MCU ``wait_until`` and ``sleep`` count the node's own clock (its control ticks,
read from its console), with a wall-clock backstop only for a node whose clock has stopped, and
timing is asserted exactly in node ticks (the console's ``move_ticks``/``fade_ticks``) rather
than against a wall clock.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient
from pymodbus.exceptions import ModbusIOException

REPO = Path(__file__).resolve().parents[2]
SIM = REPO / "firmware" / "build" / "lampnode-sim"
MCU_ELF = REPO / "firmware" / "build-mcu" / "lampnode.elf"
MCU_SIM = REPO / "scripts" / "mcu-sim"
KINDS = ("host", "mcu")
#: KINDS as fixture params: the emulated MCU keeps QEMU's virtual time, which a busy host
#: slows, so its tests are marked `alone` (scripts/test runs them after the parallel rest)
KIND_PARAMS = ("host", pytest.param("mcu", marks=pytest.mark.alone))
REGISTERS = json.loads((REPO / "rig" / "registers.json").read_text())

HR = {r["name"]: r["address"] for r in REGISTERS["holding"]}
IR = {r["name"]: r["address"] for r in REGISTERS["input"]}
STATUS = {k: 1 << v for k, v in REGISTERS["status_bits"].items()}
FAULT = {k: 1 << v for k, v in REGISTERS["fault_bits"].items()}
MOTORS = REGISTERS["motors"]

REPLY_TIMEOUT = 1.0  # s, for requests that are answered
SILENCE_TIMEOUT = 0.3  # s, for requests that must not be
#: wall seconds per node second after which a wait gives up although the node's clock has
#: not run out: only a node whose clock (nearly) stopped reaches it (module docstring)
STOPPED_CLOCK = 100.0


def s16(v: int) -> int:
    return v - 65536 if v >= 32768 else v


def u16(v: int) -> int:
    return v & 0xFFFF


def missing(kind: str) -> str | None:
    """Why nodes of this kind cannot run here, or None."""
    if kind == "host" and not (SIM.is_file() and os.access(SIM, os.X_OK)):
        return f"{SIM.relative_to(REPO)} is not built (scripts/test builds it with cmake)"
    if kind == "mcu" and shutil.which("qemu-system-arm") is None:
        return "qemu-system-arm is not installed (scripts/test installs it)"
    if kind == "mcu" and not MCU_ELF.is_file():
        return f"{MCU_ELF.relative_to(REPO)} is not built (scripts/mcu-build)"
    return None


def node_command(kind: str) -> list[str]:
    """The program that runs one lamp node (or several on one line) of this kind."""
    return [str(SIM)] if kind == "host" else [sys.executable, str(MCU_SIM)]


class Sim:
    """One running simulator: its pty path, stdin control channel and a Modbus client."""

    def __init__(self, *args: str, unit: int = 1, pass_unit: bool = True,
                 kind: str = "host") -> None:
        """Start ``lampnode-sim --unit UNIT ARGS`` (or ``mcu-sim``, kind "mcu"); with
        pass_unit=False no --unit is given (the node then uses its persisted unit id) and
        ``unit`` is only whom we address."""
        self.unit = unit
        self.kind = kind
        self.mcu = kind == "mcu"
        self.exit_code: int | None = None
        self.args = [*node_command(kind), *(["--unit", str(unit)] if pass_unit else []), *args]
        # The Debug build has ASan; the firmware allocates nothing, and LeakSanitizer's exit-time
        # check can fail spuriously where ptrace is restricted, so it is off for the simulator.
        env = dict(os.environ)
        env["ASAN_OPTIONS"] = ":".join(filter(None, [env.get("ASAN_OPTIONS"), "detect_leaks=0"]))
        self.proc = subprocess.Popen(
            self.args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, bufsize=1, env=env,
        )
        first = self._readline(60.0 if self.mcu else 20.0)  # generous: a loaded host
        if not first.startswith("PTY "):
            self.proc.kill()
            raise RuntimeError(f"lampnode-sim said {first!r}, stderr: {self.proc.stderr.read()}")
        self.path = first.split(maxsplit=1)[1].strip()
        # A generous timeout: on a loaded CI machine a process can wait 200 ms for a CPU (and
        # an emulator, which needs more CPU than the simulator, longer).
        self.reply_timeout = REPLY_TIMEOUT * (3.0 if self.mcu else 1.0)
        self.client = self.new_client(self.reply_timeout)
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
        return self._readline(60.0).strip()  # mcu-sim waits up to 30 s for its node's console

    def status_fields(self) -> dict[str, str]:
        """The console's ``status`` line as a dict (the first node's, on a shared line)."""
        line = self.control("status").split(" | ")[0]
        assert line.startswith("STATUS "), line
        return dict(re.findall(r"(\w+)=(\S+)", line))

    def node_ticks(self) -> int:
        """Control ticks the node has run: its own milliseconds (MCU: virtual time)."""
        return int(self.status_fields()["ticks"])

    def node_seconds(self) -> Callable[[], float]:
        """A clock of the node's time [s] since now: the wall clock on the host (the simulator
        runs in real time), the node's control ticks on the MCU (QEMU's virtual time)."""
        if not self.mcu:
            t0 = time.monotonic()
            return lambda: time.monotonic() - t0
        n0 = self.node_ticks()
        return lambda: (self.node_ticks() - n0) / 1000.0

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass for the node: wall time on the host, node ticks on the MCU."""
        if not self.mcu:
            time.sleep(seconds)
            return
        clock, t0 = self.node_seconds(), time.monotonic()
        time.sleep(seconds)
        while clock() < seconds:
            if time.monotonic() - t0 > seconds * STOPPED_CLOCK:
                raise AssertionError(f"the node's clock ran {clock():.3f} s of the {seconds} s "
                                     f"slept in {time.monotonic() - t0:.0f} s of wall time")
            time.sleep(0.02)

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
        """Poll cond until it holds or ``timeout`` [s] of node time passes (``node_seconds``);
        return the wall time waited [s]. A poll the node did not answer in reply_timeout
        counts as "not yet" (an emulated MCU on a loaded host can miss one), so only a node
        silent for the whole wait fails it, naming the last error."""
        clock, t0 = self.node_seconds(), time.monotonic()
        missed: ModbusIOException | None = None
        while True:
            ran = clock()  # before cond: a cond true at the last moment still counts
            try:
                if cond():
                    return time.monotonic() - t0
            except ModbusIOException as e:
                missed = e
            wall = time.monotonic() - t0
            if ran >= timeout or wall > timeout * STOPPED_CLOCK:
                break
            time.sleep(0.02)
        why = f" (last poll: {missed})" if missed else ""
        raise AssertionError(f"timed out after {ran:.2f} s of node time ({wall:.1f} s of wall "
                             f"time) waiting for {what}{why}")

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
                raise AssertionError(f"{self.args[0]} did not exit on signal") from None
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            f.close()
        self.exit_code = self.proc.returncode
        return self.exit_code
