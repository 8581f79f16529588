"""Modbus RTU for the simulators: CRC, PDU handling, and a multi-drop line on a pseudo-terminal.

A pseudo-terminal has no line timing (GUIDE §5): baud settings change nothing and frames
arrive in one read. :class:`PtyRtuServer` therefore frames requests by function code, length
and CRC, and *models the line*: with a character time τ = 10/baud [s] (8N1) and the
inter-frame gap t3.5 (3.5 τ, but 1.75 ms above 19200 baud — Modbus over Serial Line v1.02
§2.5.1.1), a request of n bytes seen at t occupies the line from s = max(t, line free) to
e = s + n τ; the reply of m bytes goes out after t3.5 and is written to the pty when its last
byte would have arrived, at e + t3.5 + m τ; the line is free again t3.5 later. So a client
sees the response times of a real 115200-baud line, never faster.

Framing is the firmware's (firmware/src/modbus_rtu.c, :class:`RtuFramer`), so both answer the
same byte stream alike: after each byte, a request is complete when the bytes from some
offset form a request of the length its function code implies with a good CRC (leading noise
and the rest of a partial frame before it are dropped); a silence ends any other frame,
which is acted on if its CRC holds. A run longer than the 256-byte RTU ADU (Modbus over
Serial Line v1.02 §2.5.1.1) cannot be a frame: it is discarded at the next silence.

A slave never answers a bad CRC, a foreign unit id or a broadcast (unit 0, writes acted on).
A frame ended by a silence with a bad CRC is logged as a request with ``bad_crc`` (its first
byte as the unit), never acted on.
"""

from __future__ import annotations

import os
import select
import struct
import time
from typing import TYPE_CHECKING

from rig.sim.node import LampNode, ModbusException
from rig.sim.pty import PtyDevice

if TYPE_CHECKING:
    from rig.sim.traffic import TrafficLog


def crc16(data: bytes) -> int:
    """Modbus CRC-16 (poly 0xA001 reflected, init 0xFFFF); sent low byte first."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def with_crc(frame: bytes) -> bytes:
    return frame + struct.pack("<H", crc16(frame))


def char_time(baud: int) -> float:
    """Time of one character on the line [s]: 10 bits (start, 8 data, stop) / baud."""
    return 10.0 / baud


def gap_time(baud: int) -> float:
    """Inter-frame silence t3.5 [s]: 3.5 characters, fixed 1.75 ms above 19200 baud."""
    return 1.75e-3 if baud > 19200 else 3.5 * char_time(baud)


ADU_MAX = 256  # [bytes] the longest RTU frame: unit, PDU of up to 253 bytes, CRC
_FIXED_LENGTH = {0x07: 4, 0x0B: 4, 0x0C: 4, 0x11: 4, 0x01: 8, 0x02: 8, 0x03: 8, 0x04: 8,
                 0x05: 8, 0x06: 8, 0x08: 8, 0x16: 10}
_COUNTED_LENGTH = {0x0F: (6, 9), 0x10: (6, 9), 0x17: (10, 13)}  # byte-count offset, overhead


def request_length(buf: bytes | bytearray, at: int = 0) -> int | None:
    """Length [bytes] of the RTU request frame starting at ``buf[at]`` by its function code
    (the firmware's table); None = need more bytes, 0 = unknown (ends at a silence).
    FC08 is taken with one data word; a longer diagnostics request ends at a silence."""
    if len(buf) - at < 2:
        return None
    fc = buf[at + 1]
    if fc in _FIXED_LENGTH:
        return _FIXED_LENGTH[fc]
    if fc in _COUNTED_LENGTH:
        where, overhead = _COUNTED_LENGTH[fc]
        return None if len(buf) - at <= where else overhead + buf[at + where]
    return 0


def crc_ok(frame: bytes | bytearray) -> bool:
    """At least 4 bytes whose last two are the CRC of the rest, low byte first."""
    return len(frame) >= 4 and crc16(frame[:-2]) == frame[-2] | frame[-1] << 8


class RtuFramer:
    """Request frames out of a byte stream, as the firmware frames them.

    :meth:`feed` returns the requests completed by the bytes given (by the length rule);
    :meth:`silence` is called after t3.5 without bytes and returns what it ended, if that
    is a frame. The buffer keeps the last :data:`ADU_MAX` bytes; a run that overflowed it
    is never a frame."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.overrun = False

    @property
    def pending(self) -> bool:
        return bool(self.buf)

    def feed(self, data: bytes) -> list[bytes]:
        frames = []
        for b in data:
            if len(self.buf) == ADU_MAX:
                del self.buf[0]
                self.overrun = True
            self.buf.append(b)
            if (frame := self._length_rule()) is not None:
                frames.append(frame)
        return frames

    def _length_rule(self) -> bytes | None:
        """The first offset k from which the buffer is one whole request (the firmware
        tries every k; only these can be: a fixed length ending here, or a counted
        function code at k + 1)."""
        buf, n = self.buf, len(self.buf)
        starts = {n - w for w in set(_FIXED_LENGTH.values()) if n >= w}
        for fc in _COUNTED_LENGTH:
            at = buf.find(fc, 1)
            while at != -1:
                starts.add(at - 1)
                at = buf.find(fc, at + 1)
        for k in sorted(starts):
            if k + 4 > n or buf[k] > 247:  # too short, or not a unit id
                continue
            want = request_length(buf, k)
            if want and k + want == n and crc_ok(buf[k:]):
                return self._take(k)
        return None

    def silence(self) -> bytes | None:
        """End the frame: the bytes so far if their CRC holds and none was lost, else None."""
        good = not self.overrun and crc_ok(self.buf)
        frame = self._take(0)
        return frame if good else None

    def _take(self, at: int) -> bytes:
        frame = bytes(self.buf[at:])
        self.buf.clear()
        self.overrun = False
        return frame


def handle_pdu(node: LampNode, pdu: bytes) -> bytes | None:
    """Act on one request PDU (function code + data) and return the response PDU, or None
    for no reply (an exception response seen on the line is not a request). A request of
    a supported function with the wrong length for it is refused with exception 03, an
    unsupported function (or FC08 sub-function ≠ 0) with 01, as the firmware does."""
    fc = pdu[0]
    if fc & 0x80:
        return None
    try:
        if fc in (3, 4, 6) and len(pdu) != 5 or fc == 16 and len(pdu) < 6:
            raise ModbusException(3)
        if fc in (3, 4):
            addr, count = struct.unpack(">HH", pdu[1:5])
            regs = (node.read_holding if fc == 3 else node.read_input)(addr, count)
            return bytes([fc, 2 * len(regs)]) + struct.pack(f">{len(regs)}H", *regs)
        if fc == 6:
            addr, value = struct.unpack(">HH", pdu[1:5])
            node.write_holding(addr, [value])
            return pdu
        if fc == 16:
            addr, count, nbytes = struct.unpack(">HHB", pdu[1:6])
            if nbytes != 2 * count or len(pdu) != 6 + nbytes:
                raise ModbusException(3)
            node.write_holding(addr, list(struct.unpack(f">{count}H", pdu[6:])))
            return pdu[:5]
        if fc == 8:
            return diagnostics(pdu)
        raise ModbusException(1)
    except ModbusException as exc:
        return bytes([fc | 0x80, exc.code])


def diagnostics(pdu: bytes) -> bytes:
    """FC08: sub-function 0 (return query data) echoes the request; others are refused."""
    if len(pdu) < 3:
        raise ModbusException(3)
    if pdu[1:3] != b"\0\0":
        raise ModbusException(1)
    return pdu


def serve_pdu(nodes: dict[int, LampNode], unit: int, pdu: bytes) -> bytes | None:
    """One request PDU for ``unit`` on a line of ``nodes`` (RTU or TCP), with the node's
    injected faults: the reply PDU, or None when nobody answers (a foreign unit id, a
    broadcast — unit 0, writes acted on by every node — or a request lost on the way)."""
    return serve_request(nodes, unit, pdu)[0]


def serve_request(nodes: dict[int, LampNode], unit: int, pdu: bytes
                  ) -> tuple[bytes | None, list[str]]:
    """:func:`serve_pdu` and the faults that acted on the request (for the traffic log)."""
    if unit == 0:
        broadcast(nodes, pdu)
        return None, []
    node = nodes.get(unit)
    if node is None:
        return None, []
    verdict, why = node.faults.classify(pdu[0])
    injected = [why] if why else []
    if verdict == "silent":
        return None, injected
    node.frame_received()
    if verdict == "exception":
        return bytes([pdu[0] | 0x80, node.faults.exception or 4]), injected
    if hasattr(node, "transact"):  # a firmware node (rig/sim/firmware.py) answers itself
        return node.transact(pdu), injected
    return handle_pdu(node, pdu), injected


def broadcast(nodes: dict[int, LampNode], pdu: bytes) -> None:
    """A write to unit 0: acted on by every node, answered by none (a firmware line gets
    the frame once, its nodes act on it themselves)."""
    if pdu[0] not in (6, 16):
        return
    lines = set()
    for node in nodes.values():
        line = getattr(node, "line", None)
        if line is None:
            handle_pdu(node, pdu)
        elif id(line) not in lines:
            lines.add(id(line))
            line.transact(0, pdu)


class PtyRtuServer(PtyDevice):
    """Simulated lamp nodes sharing one RTU line on a pseudo-terminal.

    ``nodes`` maps unit id → :class:`LampNode`. Clients open :attr:`path` (e.g. with pyserial).
    ``pace=False`` answers at once (no line model). Statistics: ``frames``, ``bytes_in``,
    ``bytes_out``, ``bad_crc``. ``log``: a :class:`rig.sim.traffic.TrafficLog` that gets
    every request and reply.
    """

    thread_name = "rtu-sim"

    def __init__(self, nodes: dict[int, LampNode], baud: int = 115200, pace: bool = True,
                 log: TrafficLog | None = None) -> None:
        self.nodes, self.baud, self.pace, self.log = nodes, baud, pace, log
        super().__init__()
        self.frames = self.bytes_in = self.bytes_out = self.bad_crc = 0
        self.line_free = 0.0

    def _run(self) -> None:
        framer = RtuFramer()
        t_first = 0.0
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.005 if framer.pending else 0.05)
            if not r:
                if framer.pending:  # silence ends the frame: acted on if its CRC holds
                    raw = bytes(framer.buf)
                    frame = framer.silence()
                    if frame is None:
                        self._line_busy(len(raw), t_first)
                        self.bad_crc += 1
                        self._record("request", raw[0], raw, [], bad_crc=True)
                    else:
                        self._frame(frame, t_first)
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            if not framer.pending:
                t_first = time.monotonic()
            self.bytes_in += len(data)
            for frame in framer.feed(data):
                self._frame(frame, t_first)
                t_first = time.monotonic()

    def _line_busy(self, n: int, t_rx: float) -> float:
        """n bytes received from t_rx occupy the line; returns when their last byte ended."""
        start = max(t_rx, self.line_free) if self.pace else t_rx
        end = start + n * char_time(self.baud)
        self.line_free = end + gap_time(self.baud)
        return end

    def _frame(self, frame: bytes, t_rx: float) -> None:
        tau, gap = char_time(self.baud), gap_time(self.baud)
        end = self._line_busy(len(frame), t_rx)
        self.frames += 1
        unit, pdu = frame[0], frame[1:-2]
        reply, injected = serve_request(self.nodes, unit, pdu)
        self._record("request", unit, frame, injected)
        if reply is None:
            return
        node = self.nodes[unit]
        out = with_crc(bytes([unit]) + reply)
        fate, why = node.faults.reply_fate()
        if fate == "drop":
            self._record("reply", unit, out, [why], sent=False)
            return
        if fate == "corrupt":
            out = out[:-1] + bytes([out[-1] ^ 0x5A])
        delay = node.faults.reply_delay()
        due = end + gap + len(out) * tau + delay
        if self.pace or delay:
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        self.line_free = max(self.line_free, due + gap)
        self._record("reply", unit, out, [why] * bool(why) + ["delay_s"] * bool(delay))
        try:
            os.write(self.master, out)
            self.bytes_out += len(out)
        except OSError:
            pass

    def _record(self, direction: str, unit: int, frame: bytes, injected: list[str],
                sent: bool = True, bad_crc: bool = False) -> None:
        if self.log is not None:
            fc = frame[1] if len(frame) > 1 else 0
            self.log.record(f"modbus-rtu:{self.path}", direction, unit, frame, fc,
                            injected, sent=sent, bad_crc=bad_crc)
