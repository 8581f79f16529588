"""Firmware lamp nodes behind the simulators' faults: lampnode-sim as the node, `rig sim` as
the line (`rig sim --firmware PATH`).

:class:`FirmwareLine` starts the firmware simulator (firmware/build/lampnode-sim, the real
firmware core on a pseudo-terminal) with one ``--unit`` per Modbus lamp of the patch, all on
its one pty, and holds that pty as the only master on it. :class:`FirmwareNode` is one of its
units as the listeners see a node: a request that passes the unit's
:class:`rig.sim.faults.Faults` is framed (unit, PDU, CRC) and written to the firmware's pty,
and the firmware's own reply, checked and unframed, goes back through the reply faults. So the
controller under test talks to the firmware over RTU (on `rig sim`'s pty) or TCP (`rig sim`
is then a TCP-to-RTU gateway), with the same fault vocabulary, control API, stdin commands
and traffic log as for the Python nodes.

Faults are the gateway's, except ``stall``: that is passed to the firmware's own stdin
(``@UNIT stall MOTOR`` / ``unstall``), whose motor model then stops the motor and latches
the stall bit itself. A request answered with an injected ``exception`` is not sent on, so it
does not feed the firmware's watchdog (a Python node counts it as a frame). The state is the
firmware's ``status`` line (level, positions, status and fault bits, commit sequence, frame
counters): it has no motor targets, which the Python node reports.
"""

from __future__ import annotations

import os
import re
import select
import subprocess
import tempfile
import termios
import threading
import tty
from pathlib import Path
from typing import Any

from rig.childproc import LineReader, die_with_parent, stop_process
from rig.regmap import load_regmap
from rig.sim.fault_spec import FaultSpecError
from rig.sim.faults import Faults
from rig.sim.rtu import crc_ok, with_crc

REPLY_TIMEOUT_S = 2.0  # [s] for the firmware's first reply byte (generous on a loaded host)
START_TIMEOUT_S = 20.0  # [s] for the simulator's PTY line


class FirmwareError(RuntimeError):
    """The firmware simulator could not be started or stopped answering (one line)."""


def _reply_length(buf: bytes, request_len: int) -> int | None:
    """Length [bytes] of the RTU reply starting ``buf`` (unit, fc, ..., CRC); None when
    more bytes are needed to know it, 0 when only a silence can end it."""
    if len(buf) < 2:
        return None
    fc = buf[1]
    if fc & 0x80:
        return 5
    if fc in (3, 4):
        return 5 + buf[2] if len(buf) >= 3 else None
    if fc in (5, 6, 15, 16):
        return 8
    if fc == 8:
        return request_len
    return 0


class FirmwareLine:
    """One lampnode-sim process serving ``units`` on its pty, driven from this process."""

    def __init__(self, binary: str | Path, units: list[int], baud: int = 115200) -> None:
        self.binary, self.units = str(binary), list(units)
        self.lock = threading.Lock()  # one frame on the line at a time
        self._cmd_lock = threading.Lock()
        env = dict(os.environ)  # the Debug build has ASan; leak checks at exit can fail
        env["ASAN_OPTIONS"] = ":".join(filter(None, [env.get("ASAN_OPTIONS"),  # under ptrace
                                                     "detect_leaks=0"]))
        args = [self.binary, *(f for u in units for f in ("--unit", str(u))),
                "--baud", str(baud)]
        self._err = tempfile.TemporaryFile()  # what it says when it refuses to start
        try:
            self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=self._err, env=env,
                                         preexec_fn=die_with_parent)
        except OSError as exc:
            self._err.close()
            raise FirmwareError(f"cannot run {self.binary}: {exc.strerror or exc}") from None
        self._out = LineReader(self.proc)
        first = self._out.next(START_TIMEOUT_S) or ""
        if not first.startswith("PTY "):
            try:
                self.proc.wait(5)  # it refused: let it finish saying why
            except subprocess.TimeoutExpired:
                pass
            why = first or self._said()
            self.stop()
            raise FirmwareError(f"{self.binary} did not start: {why}")
        self.path = first.split(maxsplit=1)[1]
        self.fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)

    def _said(self) -> str:
        """The last line the simulator wrote on stderr (after it exited)."""
        self._err.seek(0)
        lines = self._err.read().decode("utf-8", "replace").strip().splitlines()
        return lines[-1] if lines else "no output"

    def command(self, line: str) -> str:
        """One command on the simulator's stdin (``@1 stall cone``, ``status``) and its
        reply line; FirmwareError when it does not answer."""
        with self._cmd_lock:
            try:
                self.proc.stdin.write(line.encode() + b"\n")
                self.proc.stdin.flush()
            except OSError:
                raise FirmwareError(f"{self.binary} has exited") from None
            reply = self._out.next(5.0)
        if not reply:
            raise FirmwareError(f"{self.binary} did not answer '{line}'")
        return reply

    def transact(self, unit: int, pdu: bytes) -> bytes | None:
        """Send one request to the firmware; its reply PDU (None: no reply or a bad one)."""
        frame = with_crc(bytes([unit]) + pdu)
        with self.lock:
            try:
                buf = self._exchange(frame, unit != 0)
            except (OSError, TypeError, ValueError):  # the line is closed: stopping
                return None
        if len(buf) < 4 or buf[0] != unit or not crc_ok(buf):
            return None
        return buf[1:-2]

    def _exchange(self, frame: bytes, answered: bool) -> bytes:
        """Write ``frame``; the reply's bytes (b"" when none is due or none came)."""
        termios.tcflush(self.fd, termios.TCIFLUSH)  # nothing stale counts as the reply
        os.write(self.fd, frame)
        buf, wait = b"", REPLY_TIMEOUT_S
        while answered and select.select([self.fd], [], [], wait)[0]:
            buf += os.read(self.fd, 512)
            want = _reply_length(buf, len(frame))
            if want and len(buf) >= want:
                return buf[:want]
            wait = 0.05  # the rest of a frame follows at once on a pty
        return buf

    def stop(self) -> None:
        """End the simulator (SIGTERM, then kill) and close the pty."""
        if getattr(self, "fd", None) is not None:
            os.close(self.fd)
            self.fd = None
        stop_process(self.proc)
        self._err.close()


_STATUS = re.compile(r"(\w+)=(\S+)")


class FirmwareNode:
    """One unit of a :class:`FirmwareLine` as the simulators' servers see a node."""

    def __init__(self, line: FirmwareLine, unit: int) -> None:
        self.line, self.unit = line, unit
        self.faults = Faults()
        self.motors = load_regmap().motors
        self.lock = threading.RLock()
        self._stalled: set[str] = set()

    def transact(self, pdu: bytes) -> bytes | None:
        """The firmware's reply PDU to a request PDU (None: it sent none)."""
        return self.line.transact(self.unit, pdu)

    def frame_received(self) -> None:
        """The firmware feeds its own watchdog from the frames it receives."""

    def faults_changed(self) -> None:
        """Pass a changed ``stall`` on to the firmware's motor model."""
        with self.lock:
            want = set(self.faults.stall)
            for m in sorted(want - self._stalled):
                self._ok(f"@{self.unit} stall {m}")
            for m in sorted(self._stalled - want):
                self._ok(f"@{self.unit} unstall {m}")
            self._stalled = want

    def _ok(self, command: str) -> None:
        """Run a command the firmware must accept; a FaultSpecError (the one line the
        flag, control API and stdin report) when it does not."""
        try:
            reply = self.line.command(command)
        except FirmwareError as exc:
            raise FaultSpecError(f"stall: {exc}") from None
        if not reply.startswith("OK"):
            raise FaultSpecError(f"stall: the firmware refused '{command}': {reply}")

    def _status(self) -> dict[str, str]:
        line = self.line.command(f"@{self.unit} status")
        fields = dict(_STATUS.findall(line))
        if not line.startswith("STATUS") or "pos" not in fields:
            raise FirmwareError(f"the firmware's status line is '{line}'")
        return fields

    def state(self) -> dict[str, int]:
        """Measured values by input-register name, from the firmware's status line."""
        return self._state(self._status())

    def _state(self, fields: dict[str, str]) -> dict[str, int]:
        pos = [int(p) for p in fields["pos"].split(",")]
        out = {"level_out": int(fields["level"]), "status": int(fields["status"], 16),
               "faults": int(fields["faults"], 16), "commit_seq": int(fields["commit"])}
        out.update({f"{m}_pos": p for m, p in zip(self.motors, pos, strict=True)})
        return out

    def report(self) -> dict[str, Any]:
        """``GET /units`` state: :meth:`state`, the watchdog and the firmware's counters."""
        fields = self._status()
        out: dict[str, Any] = self._state(fields)
        bit = load_regmap().status_bits["watchdog_tripped"]
        out["watchdog_tripped"] = bool(out["status"] >> bit & 1)
        out["firmware"] = {k: int(fields[k]) for k in ("requests", "replies") if k in fields}
        return out


def start_firmware(binary: str | Path, units: list[int], baud: int = 115200
                   ) -> tuple[FirmwareLine, dict[int, FirmwareNode]]:
    """A started :class:`FirmwareLine` for ``units`` and its nodes by unit id."""
    line = FirmwareLine(binary, units, baud)
    return line, {u: FirmwareNode(line, u) for u in units}
