"""Simulated network DMX receivers: `rig sim --listen sacn:127.0.0.1` / `artnet:127.0.0.1`.

A :class:`NetDmxReceiver` binds UDP (port 5568 for sACN, 6454 for Art-Net; ``HOST:0`` any
free port), decodes E1.31 data packets (:func:`rig.devices.e131.parse_data_packet`: the
highest priority source of a universe wins, preview data is counted but not output, a
Stream_Terminated packet drops its source) or ArtDmx (held until the next ArtSync once an
ArtSync has been seen; ArtPoll answered with an ArtPollReply listing the patched
Port-Addresses), and feeds the simulated fixtures patched on those universes.

A :class:`rig.fixture_motion.SimFixture` has dynamics (the same as the in-process ``sim``
universes'): pan and tilt slew and the zoom travels at the patch's ``slew`` rates (default
180°/s, 120°/s, 1.5 s for the whole zoom); intensity and colour follow at once. What it
received and where its motors are is reported (``report()``; `rig sim` prints a ``RECV``
line per change of a universe).
"""

from __future__ import annotations

import socket
import threading
from dataclasses import dataclass, field
from typing import Any

from rig.devices import artnet, e131
from rig.fixture_motion import SimFixture
from rig.patch import LampPatch

__all__ = ["NetDmxReceiver", "SimFixture", "Universe", "receivers_for"]


@dataclass
class Universe:
    """What one universe received: ``data`` (512), ``packets``, the last ``source``,
    ``sequence``, ``priority``, ``preview`` packets (not output)."""

    data: bytearray = field(default_factory=lambda: bytearray(512))
    packets: int = 0
    source: str = ""
    sequence: int = -1
    priority: int = -1
    preview: int = 0
    pending: bytes | None = None  # Art-Net: held until ArtSync


class NetDmxReceiver:
    """Receives ``scheme`` ("sacn"/"artnet") on ``host``:``port`` for the patched
    ``fixtures``; ``on_change(text)`` is called with a report line when a universe changes."""

    def __init__(self, scheme: str, host: str, port: int, fixtures: dict[int, list],
                 on_change: Any = None) -> None:
        self.scheme, self.fixtures, self.on_change = scheme, fixtures, on_change
        self.universes: dict[int, Universe] = {u: Universe() for u in fixtures}
        self.synced = False
        self.lock = threading.Lock()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.host, self.port = self.sock.getsockname()[:2]
        self.sock.settimeout(0.2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True,
                                        name=f"{scheme} receiver")

    @property
    def url(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"

    def start(self) -> NetDmxReceiver:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(2048)
            except (TimeoutError, OSError):
                continue
            with self.lock:
                if self.scheme == "sacn":
                    self._sacn(data)
                else:
                    self._artnet(data, addr)

    def _sacn(self, data: bytes) -> None:
        p = e131.parse_data_packet(data)
        if p is None or p.start_code != 0:
            return
        u = self.universes.setdefault(p.universe, Universe())
        if p.preview:
            u.preview += 1
            return
        if p.terminated:
            u.priority = -1
            return
        if p.priority < u.priority:
            return
        u.priority, u.source, u.sequence = p.priority, p.source_name, p.sequence
        self._take(p.universe, u, p.slots)

    def _artnet(self, data: bytes, addr: tuple) -> None:
        op = artnet.opcode(data)
        if op == artnet.OP_POLL:
            ports = sorted(self.universes)[:4] or [0]
            if len({a >> 4 for a in ports}) != 1:
                ports = ports[:1]
            self.sock.sendto(artnet.poll_reply(self.host, "lamprig sim",
                                               "lamprig simulated Art-Net node", ports), addr)
        elif op == artnet.OP_SYNC:
            self.synced = True
            for a, u in self.universes.items():
                if u.pending is not None:
                    pending, u.pending = u.pending, None
                    self._take(a, u, pending)
        elif op == artnet.OP_DMX:
            d = artnet.parse_dmx(data)
            if d is None:
                return
            u = self.universes.setdefault(d.port_address, Universe())
            u.sequence, u.source = d.sequence, f"{addr[0]}:{addr[1]}"
            if self.synced:
                u.pending = d.data
            else:
                self._take(d.port_address, u, d.data)

    def _take(self, address: int, u: Universe, slots: bytes) -> None:
        u.packets += 1
        new = bytearray(512)
        new[:len(slots)] = slots
        changed = new != u.data
        u.data = new
        for fx in self.fixtures.get(address, []):
            fx.receive(bytes(new))
        if changed and self.on_change is not None:
            parts = [fx.report() for fx in self.fixtures.get(address, [])]
            self.on_change(f"RECV {self.scheme} universe {address} from {u.source or '?'} "
                           f"seq {u.sequence}: " + ("; ".join(parts) or "no patched fixture"))


def receivers_for(url: str, patches: list[LampPatch], speed: float, on_change: Any = None
                  ) -> NetDmxReceiver:
    """A started receiver for ``--listen url`` feeding the fixtures patched on its scheme."""
    from rig.devices import parse_url

    scheme, _, rest = url.partition(":")
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = rest, str(e131.PORT if scheme == "sacn" else artnet.PORT)
    fixtures: dict[int, list] = {}
    for lp in patches:
        if lp.fixture is None:
            continue
        u = parse_url(lp.bus)
        if u.scheme == scheme:
            addr = int(u.options.get("universe", 1 if scheme == "sacn" else 0))
            fixtures.setdefault(addr, []).append(SimFixture(lp, speed=speed))
    return NetDmxReceiver(scheme, host, int(port), fixtures, on_change).start()
