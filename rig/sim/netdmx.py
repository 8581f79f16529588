"""Simulated network DMX receivers: `rig sim --listen sacn:127.0.0.1` / `artnet:127.0.0.1`.

A :class:`NetDmxReceiver` binds UDP (port 5568 for sACN, 6454 for Art-Net; ``HOST:0`` any
free port), decodes E1.31 data packets (:func:`rig.devices.e131.parse_data_packet`: the
highest priority source of a universe wins, preview data is counted but not output, a
Stream_Terminated packet drops its source) or ArtDmx (held until the next ArtSync once an
ArtSync has been seen; ArtPoll answered with an ArtPollReply listing the patched
Port-Addresses), and feeds the simulated fixtures patched on those universes.

A :class:`SimFixture` has dynamics: pan and tilt slew at ``PAN_DEG_S`` / ``TILT_DEG_S``,
zoom travels its full range in ``ZOOM_S``; intensity and colour follow at once. What it
received and where its motors are is reported (``report()``; `rig sim` prints a ``RECV``
line per change of a universe).
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from rig.devices import artnet, e131
from rig.patch import LampPatch

PAN_DEG_S = 180.0  # [°/s]
TILT_DEG_S = 120.0  # [°/s]
ZOOM_S = 1.5  # [s] for the full zoom range


@dataclass
class SimFixture:
    """One patched fixture lamp fed from a universe, with motor dynamics (``speed`` ×)."""

    patch: LampPatch
    speed: float = 1.0
    target: dict[str, Any] = field(default_factory=dict)
    now: dict[str, float] = field(default_factory=dict)
    t_last: float = field(default_factory=time.monotonic)

    def receive(self, universe: bytes) -> None:
        fm = self.patch.fixture
        first = self.patch.first_channel - 1
        tw = fm.decode(fm.values(universe[first:first + fm.span]))
        self.advance()
        self.target = tw
        for k in ("pan_deg", "tilt_deg", "cone_deg"):
            if k in tw:
                self.now.setdefault(k, tw[k])

    def advance(self) -> None:
        """Move the motors towards their targets for the time since the last call."""
        t = time.monotonic()
        dt, self.t_last = (t - self.t_last) * self.speed, t
        zr = self.patch.fixture.zoom_range()
        rates = {"pan_deg": PAN_DEG_S, "tilt_deg": TILT_DEG_S,
                 "cone_deg": (zr[1] - zr[0]) / ZOOM_S if zr else 0.0}
        for k, rate in rates.items():
            if k in self.target and k in self.now:
                d = self.target[k] - self.now[k]
                step = rate * dt
                self.now[k] = self.target[k] if abs(d) <= step else self.now[k] + step * (
                    1 if d > 0 else -1)

    @property
    def moving(self) -> bool:
        self.advance()
        return any(abs(self.now[k] - self.target[k]) > 1e-9 for k in self.now)

    def report(self) -> str:
        self.advance()
        t = self.target
        parts = [f"level {t['level']:.4f}"] if "level" in t else []
        for k, name in (("cone_deg", "cone"), ("pan_deg", "pan"), ("tilt_deg", "tilt")):
            if k in t:
                parts.append(f"{name} {self.now[k]:.2f}°" + (
                    f" (→ {t[k]:.2f}°)" if abs(self.now[k] - t[k]) > 1e-9 else ""))
        if "color" in t:
            parts.append("color " + "/".join(f"{c:.3f}" for c in t["color"]))
        return f"{self.patch.lamp}: " + ", ".join(parts)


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
