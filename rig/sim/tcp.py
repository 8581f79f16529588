"""Simulated lamp nodes behind a Modbus TCP server, with our own MBAP framing.

Each application data unit (Modbus Messaging on TCP/IP Implementation Guide v1.0b §3.1) is
a 7-byte MBAP header — transaction id, protocol id (0 = Modbus), length (the bytes that
follow it: unit id and PDU), unit id — then the PDU. TCP is a byte stream, so the server
frames by the length field: one segment may carry several requests (pipelining: each is
answered, in order) or a part of one (it waits for the rest). A header that cannot be
trusted is handled as the guide allows:

- protocol id ≠ 0 with a plausible length: not Modbus; that ADU is dropped, no reply, and
  the connection goes on with the next one;
- length outside 2..254 (a PDU of 1..253 bytes): nothing after it can be framed, so this
  connection is closed; other connections and new ones are served as before.

The PDU is answered by :func:`rig.sim.rtu.serve_request`, the code path of the RTU simulator:
the two transports give the same answers (FC01/FC02: exception 01, the map has no coils;
FC03 of 126 registers: exception 03). Unknown unit ids stay silent, as on a real line, and
unit 0 is a broadcast (writes acted on, no reply). pymodbus 3.16's server is not used: it
answered one request of three sent in one segment, never recovered from a bad header, and
answered FC01/FC02 from the holding registers (measured; see docs/rig.md).

Faults (:class:`rig.sim.faults.Faults`): exceptions, reply delays and dropped replies as on
RTU; ``disconnect_after`` closes the connection of the request that found the node gone.
"""

from __future__ import annotations

import ipaddress
import socket
import socketserver
import struct
import threading
import time
from typing import TYPE_CHECKING, NamedTuple

from rig.sim.node import LampNode
from rig.sim.rtu import serve_request

if TYPE_CHECKING:
    from rig.sim.traffic import TrafficLog

MBAP = struct.Struct(">HHHB")  # transaction id, protocol id, length, unit id
MIN_LENGTH, MAX_LENGTH = 2, 254  # unit id + PDU of 1..253 bytes


class _Connection(socketserver.BaseRequestHandler):
    server: _Server

    def handle(self) -> None:
        owner, sock = self.server.owner, self.request
        owner.track(sock, True)
        try:
            buf = bytearray()
            while (data := _recv(sock)) is not None:
                buf += data
                if not owner.serve_buffer(sock, buf):
                    return
        finally:
            owner.track(sock, False)


def _recv(sock: socket.socket) -> bytes | None:
    try:
        data = sock.recv(4096)
    except OSError:
        return None
    return data or None


class _Server(socketserver.ThreadingTCPServer):
    allow_reuse_address = True  # rebinding after TIME_WAIT; a live listener still refuses
    daemon_threads = True
    owner: TcpNodeServer


class _Server6(_Server):
    address_family = socket.AF_INET6


class ListenAddress(NamedTuple):
    """Where to listen: ``host`` as written (brackets of an IPv6 literal removed), ``port``
    (0: any free one) and whether every address the host resolves to is a loopback one."""

    host: str
    port: int
    loopback: bool


def listen_address(target: str) -> ListenAddress:
    """Parse and resolve ``HOST:PORT``; ValueError with the reason when it is unusable."""
    host, _, port = target.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not host or not port.isdigit() or int(port) > 65535:
        raise ValueError("must be modbus-tcp:HOST:PORT with a port 0..65535 (0: any free "
                         "port)")
    try:
        infos = socket.getaddrinfo(host, int(port), type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ValueError(f"cannot resolve host '{host}': "
                         f"{getattr(exc, 'strerror', None) or exc}") from None
    loop = all(ipaddress.ip_address(i[4][0].split("%")[0]).is_loopback for i in infos)
    return ListenAddress(host, int(port), loop)


class TcpNodeServer:
    """Serve ``nodes`` (unit id → :class:`LampNode`) on host:port (0: any free port) from a
    background thread. Counters: ``frames`` answered or acted on, ``dropped`` (protocol id
    ≠ 0), ``closed_bad`` (connections closed on a bad length). ``log``: a
    :class:`rig.sim.traffic.TrafficLog` that gets every request and reply."""

    def __init__(self, nodes: dict[int, LampNode], host: str = "127.0.0.1", port: int = 0,
                 log: TrafficLog | None = None) -> None:
        self.nodes, self.host, self.port, self.log = nodes, host, port, log
        self.frames = self.dropped = self.closed_bad = 0
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._socks: set[socket.socket] = set()
        self._lock = threading.Lock()

    # -- framing ------------------------------------------------------------------------
    def serve_buffer(self, sock: socket.socket, buf: bytearray) -> bool:
        """Answer every complete ADU at the start of ``buf`` (consumed); False = close."""
        while len(buf) >= MBAP.size:
            tid, pid, length, unit = MBAP.unpack_from(buf)
            if not MIN_LENGTH <= length <= MAX_LENGTH:
                self.closed_bad += 1
                return False
            if len(buf) < 6 + length:
                return True
            adu = bytes(buf[:6 + length])
            del buf[:6 + length]
            if pid != 0:
                self.dropped += 1
                continue
            if not self._answer(sock, adu):
                return False
        return True

    def _answer(self, sock: socket.socket, adu: bytes) -> bool:
        """Act on one request and send its reply; False when the node has gone away."""
        tid, _, _, unit = MBAP.unpack_from(adu)
        pdu, t_rx = adu[MBAP.size:], time.time()
        self.frames += 1
        reply, injected = serve_request(self.nodes, unit, pdu)
        self._record("request", unit, adu, injected, t=t_rx)
        node = self.nodes.get(unit)
        if reply is None:
            return not (node is not None and node.faults.disconnected)
        out = MBAP.pack(tid, 0, len(reply) + 1, unit) + reply
        fate, why = node.faults.reply_fate()
        if fate == "drop":
            self._record("reply", unit, out, [why], sent=False)
            return True
        node.faults.wait_gate(pdu[0])
        if delay := node.faults.reply_delay():
            time.sleep(delay)
        self._record("reply", unit, out, ["delay_s"] if delay else [])  # before the client
        try:                                                              # may read it
            sock.sendall(out)
        except OSError:
            return False
        return True

    def _record(self, direction: str, unit: int, adu: bytes, injected: list[str],
                sent: bool = True, t: float | None = None) -> None:
        if self.log is not None:
            self.log.record(self.url, direction, unit, adu, adu[MBAP.size], injected,
                            sent=sent, t=t)

    def track(self, sock: socket.socket, alive: bool) -> None:
        with self._lock:
            (self._socks.add if alive else self._socks.discard)(sock)

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> TcpNodeServer:
        """Bind and listen (OSError when the address is unusable), then serve."""
        cls = _Server6 if ":" in self.host else _Server
        self._server = cls((self.host, self.port), _Connection)
        self._server.owner = self
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        kwargs={"poll_interval": 0.05},
                                        name=f"tcp-sim {self.host}:{self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop listening and close every open connection."""
        if self._server is None:
            return
        self._server.shutdown()
        self._server.server_close()
        with self._lock:
            for sock in self._socks:
                try:
                    sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
        if self._thread is not None:
            self._thread.join(5.0)
        self._server = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"modbus-tcp:{host}:{self.port}"

    def __enter__(self) -> TcpNodeServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
