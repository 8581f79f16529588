"""Modbus RTU for the simulators: CRC, PDU handling, and a multi-drop line on a pseudo-terminal.

A pseudo-terminal has no line timing (GUIDE §5): baud settings change nothing and frames
arrive in one read. :class:`PtyRtuServer` therefore frames requests by function code, length
and CRC, and *models the line*: with a character time τ = 10/baud [s] (8N1) and the
inter-frame gap t3.5 (3.5 τ, but 1.75 ms above 19200 baud — Modbus over Serial Line v1.02
§2.5.1.1), a request of n bytes seen at t occupies the line from s = max(t, line free) to
e = s + n τ; the reply of m bytes goes out after t3.5 and is written to the pty when its last
byte would have arrived, at e + t3.5 + m τ; the line is free again t3.5 later. So a client
sees the response times of a real 115200-baud line, never faster.

A slave never answers a bad CRC, a foreign unit id or a broadcast (unit 0, writes acted on).
"""

from __future__ import annotations

import os
import select
import struct
import time

from rig.sim.node import LampNode, ModbusException
from rig.sim.pty import PtyDevice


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


def request_length(buf: bytes) -> int | None:
    """Length [bytes] of the RTU request frame at the start of ``buf``; None = need more,
    -1 = unknown function (frame extends to the end of what arrived)."""
    if len(buf) < 2:
        return None
    fc = buf[1]
    if fc in (3, 4, 6):
        return 8
    if fc == 16:
        return None if len(buf) < 7 else 9 + buf[6]
    return -1


def handle_pdu(node: LampNode, pdu: bytes) -> bytes:
    """Act on one request PDU (function code + data) and return the response PDU."""
    fc = pdu[0]
    try:
        if fc in (3, 4) and len(pdu) == 5:
            addr, count = struct.unpack(">HH", pdu[1:5])
            regs = (node.read_holding if fc == 3 else node.read_input)(addr, count)
            return bytes([fc, 2 * len(regs)]) + struct.pack(f">{len(regs)}H", *regs)
        if fc == 6 and len(pdu) == 5:
            addr, value = struct.unpack(">HH", pdu[1:5])
            node.write_holding(addr, [value])
            return pdu
        if fc == 16 and len(pdu) >= 6:
            addr, count, nbytes = struct.unpack(">HHB", pdu[1:6])
            if nbytes != 2 * count or len(pdu) != 6 + nbytes:
                raise ModbusException(3)
            node.write_holding(addr, list(struct.unpack(f">{count}H", pdu[6:])))
            return pdu[:5]
        raise ModbusException(1)
    except ModbusException as exc:
        return bytes([fc | 0x80, exc.code])


def serve_pdu(nodes: dict[int, LampNode], unit: int, pdu: bytes) -> bytes | None:
    """One request PDU for ``unit`` on a line of ``nodes`` (RTU or TCP), with the node's
    injected faults: the reply PDU, or None when nobody answers (a foreign unit id, a
    broadcast — unit 0, writes acted on by every node — or a request lost on the way)."""
    if unit == 0:
        if pdu[0] in (6, 16):
            for node in nodes.values():
                handle_pdu(node, pdu)
        return None
    node = nodes.get(unit)
    if node is None:
        return None
    verdict = node.faults.on_request(pdu[0])
    if verdict == "silent":
        return None
    node.frame_received()
    if verdict == "exception":
        return bytes([pdu[0] | 0x80, node.faults.exception or 4])
    return handle_pdu(node, pdu)


class PtyRtuServer(PtyDevice):
    """Simulated lamp nodes sharing one RTU line on a pseudo-terminal.

    ``nodes`` maps unit id → :class:`LampNode`. Clients open :attr:`path` (e.g. with pyserial).
    ``pace=False`` answers at once (no line model). Statistics: ``frames``, ``bytes_in``,
    ``bytes_out``, ``bad_crc``.
    """

    thread_name = "rtu-sim"

    def __init__(self, nodes: dict[int, LampNode], baud: int = 115200, pace: bool = True
                 ) -> None:
        self.nodes, self.baud, self.pace = nodes, baud, pace
        super().__init__()
        self.frames = self.bytes_in = self.bytes_out = self.bad_crc = 0
        self.line_free = 0.0

    def _run(self) -> None:
        buf = b""
        t_first = 0.0
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.005 if buf else 0.05)
            if not r:
                if buf:  # silence ends the frame: act on it if its CRC holds, else drop it
                    self._frame(buf, t_first)
                    buf = b""
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            if not buf:
                t_first = time.monotonic()
            buf += data
            self.bytes_in += len(data)
            while buf:
                n = request_length(buf)
                if n is None:
                    break
                if n == -1:
                    n = len(buf)
                if len(buf) < n:
                    break
                frame, buf = buf[:n], buf[n:]
                self._frame(frame, t_first)
                t_first = time.monotonic()

    def _frame(self, frame: bytes, t_rx: float) -> None:
        tau, gap = char_time(self.baud), gap_time(self.baud)
        start = max(t_rx, self.line_free) if self.pace else t_rx
        end = start + len(frame) * tau
        self.line_free = end + gap
        if len(frame) < 4 or crc16(frame[:-2]) != struct.unpack("<H", frame[-2:])[0]:
            self.bad_crc += 1
            return
        self.frames += 1
        unit, pdu = frame[0], frame[1:-2]
        reply = serve_pdu(self.nodes, unit, pdu)
        if reply is None:
            return
        node = self.nodes[unit]
        out = with_crc(bytes([unit]) + reply)
        fate = node.faults.on_reply()
        if fate == "drop":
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
        try:
            os.write(self.master, out)
            self.bytes_out += len(out)
        except OSError:
            pass
