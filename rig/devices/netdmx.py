"""DMX over Ethernet: sACN (E1.31) and Art-Net 4 universes as :class:`DmxBus` backends.

    sacn:127.0.0.1?universe=1&priority=100     unicast to a node (port 5568)
    sacn:multicast?universe=1                  multicast to 239.255.0.1
    sacn:127.0.0.1:5569?universe=7&preview=1   another port; preview (blind) data
    sacn:multicast?universe=1&iface=10.0.0.5    multicast out of that interface (ttl=8)
    artnet:127.0.0.1?universe=0                ArtDmx to a node, Port-Address 0 (port 6454)
    artnet:127.0.0.1?universe=0&sync=1         ... followed by an ArtSync on each change

Both send the universe from a background thread: at once after a change (``flush``), at most
``rate`` frames per second (default and maximum 44, a full DMX frame's rate), and a keep-alive
of the unchanged universe every ``keepalive`` seconds (sACN 0.8 s: E1.31 receivers time a
source out after 2.5 s; Art-Net 2 s: nodes hold the last data at least 4 s). sACN sends its
source name (``name``, default "lamprig") and a CID derived from the host and that name, so
the CID is the same in every run and a receiver sees one source (E1.31 §5.6); the sequence
number counts per universe; closing the bus sends three packets with the Stream_Terminated
option (§6.2.6) so receivers release the universe at once instead of after the time-out.
Every ``discovery`` seconds (default 10, E1.31 §8; 0 turns it off) a source sends universe
discovery packets listing every universe it is sending in this process: to 239.255.250.214
(universe 64214) when multicasting, else to the unicast destination. sACN synchronization
is not used (sync address 0): each universe acts as it arrives.

Why our own framing and not a library. ``sacn`` (1.11) sends from its own thread at a fixed
fps with a random CID unless given one, has no preview-data switch for its senders and no
per-packet control of termination; ``pyartnet`` (2.0) is an asyncio fade engine without
ArtSync or ArtPoll; ``stupidArtnet`` (1.6) sends ArtDmx and ArtSync but has no discovery
and joins ArtSync to its own timer thread. The packets are small and fully specified
(:mod:`rig.devices.e131`, :mod:`rig.devices.artnet`), so they are written here and tested
against those libraries' receivers (tests/rig_devices/test_netdmx.py): sacn's
``sACNreceiver`` and ``DataPacket.make_data_packet`` decode what we send, stupidArtnet's
``StupidArtnetServer`` what we send over Art-Net, and the other way round our simulated
receivers (`rig sim --listen sacn:...`) decode what those libraries send.

DMX has no read-back: what these buses can vouch for is what they sent.
"""

from __future__ import annotations

import re
import socket
import threading
import time
from pathlib import Path

from rig.devices import BusUrl, artnet, e131
from rig.devices.base import DmxBus
from rig.errors import BusError

MAX_RATE = 44.0
#: sACN sources of this process: CID → {bus id: universe}; when each last sent discovery
_SOURCES: dict[bytes, dict[int, int]] = {}
_LAST_DISCOVERY: dict[tuple[bytes, tuple[str, int]], float] = {}
_SOURCES_LOCK = threading.Lock()


def split_target(url: BusUrl, default_port: int) -> tuple[str, int]:
    """(host, port) of a network DMX URL's target ``host`` or ``host:port``."""
    host, sep, port = url.target.rpartition(":")
    if not sep:
        return url.target, default_port
    return host, int(port)


class NetDmxBus(DmxBus):
    """One universe sent over UDP by a background thread (see the module docstring)."""

    default_port = 0
    keepalive_s = 1.0

    def __init__(self, url: BusUrl) -> None:
        super().__init__(url)
        self.universe = int(url.options.get("universe", self.first_universe))
        self.rate = min(float(url.options.get("rate", MAX_RATE)), MAX_RATE)
        self.keepalive = float(url.options.get("keepalive", self.keepalive_s))
        self.host, self.port = split_target(url, self.default_port)
        self.dest = (self.host, self.port)
        self.sequence = 0
        try:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.setup_socket()
        except OSError as exc:
            raise BusError(f"cannot open a UDP socket for {url.text}: {exc}",
                           device=self.name) from None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._changed = threading.Event()
        self._last_send = 0.0
        self._sent_once = False
        self._thread = threading.Thread(target=self._loop, name=f"{url.scheme} {url.target}",
                                        daemon=True)
        self._thread.start()

    first_universe = 0

    def setup_socket(self) -> None:
        """Options of the UDP socket (multicast TTL, broadcast)."""

    def frames(self, data: bytes) -> list[bytes]:
        """The datagrams that send ``data`` once (sequence advanced)."""
        raise NotImplementedError

    def final_frames(self) -> list[bytes]:
        """Datagrams sent when the bus closes."""
        return []

    def _send(self, frames: list[bytes] | None = None) -> None:
        with self._lock:
            wait = self._last_send + 1.0 / self.rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # never faster than ``rate`` frames per second
            out = frames if frames is not None else self.frames(bytes(self.live))
            try:
                for f in out:
                    self.sock.sendto(f, self.dest)
            except OSError as exc:
                self.stats.failures += 1
                raise BusError(f"sending to {self.host}:{self.port} failed: {exc}",
                               device=self.name) from None
            self._last_send = time.monotonic()
            self._sent_once = True
        self.stats.requests += len(out)
        self.stats.bytes_out += sum(map(len, out))

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._changed.wait(self.keepalive)
            if self._stop.is_set():
                break
            self._changed.clear()
            if not self._sent_once:
                continue  # nothing committed yet: the first frame is the cue's
            try:
                self._send()
                self.periodic()
            except BusError:
                pass

    def periodic(self) -> None:
        """Packets other than the universe's that a source sends now and then."""

    def flush(self) -> None:
        """Send the live universe now (and go on refreshing it)."""
        self._send()
        self.periodic()

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._changed.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        try:
            if self._sent_once:
                self._send(self.final_frames())
        except BusError:
            pass
        finally:
            self.sock.close()


class SacnBus(NetDmxBus):
    """An sACN (E1.31) source of one universe: ``sacn:HOST[:PORT]?universe=N``."""

    default_port = e131.PORT
    keepalive_s = 0.8
    first_universe = 1

    def __init__(self, url: BusUrl) -> None:
        self.priority = int(url.options.get("priority", 100))
        self.preview = bool(url.options.get("preview", 0))
        self.source_name = str(url.options.get("name", "lamprig"))
        self.cid = e131.stable_cid(self.source_name, socket.gethostname())
        self.iface = str(url.options.get("iface", ""))
        self.ttl = int(url.options.get("ttl", 8))
        self.discovery_s = float(url.options.get("discovery", e131.DISCOVERY_INTERVAL_S))
        super().__init__(url)
        self.discovery_dest = self.dest
        if self.host == "multicast":
            self.dest = (e131.multicast_group(self.universe), self.port)
            self.discovery_dest = (e131.multicast_group(e131.DISCOVERY_UNIVERSE), self.port)
        with _SOURCES_LOCK:  # listed from the first discovery on (opened to be sent)
            _SOURCES.setdefault(self.cid, {})[id(self)] = self.universe

    def setup_socket(self) -> None:
        self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, self.ttl)
        self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        if self.iface:
            self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                                 socket.inet_aton(self.iface))

    def periodic(self) -> None:
        """Universe discovery (E1.31 §8): every ``discovery_s`` per source, listing every
        universe the source is sending in this process."""
        if self.discovery_s <= 0:
            return
        with _SOURCES_LOCK:
            now = time.monotonic()
            last = _LAST_DISCOVERY.get((self.cid, self.discovery_dest))
            if last is not None and now - last < self.discovery_s:
                return
            _LAST_DISCOVERY[(self.cid, self.discovery_dest)] = now
            unis = list(_SOURCES.get(self.cid, {}).values())
        frames = e131.discovery_packets(self.cid, self.source_name, unis)
        try:
            for f in frames:
                self.sock.sendto(f, self.discovery_dest)
        except OSError:
            self.stats.failures += 1
            return
        self.stats.requests += len(frames)
        self.stats.bytes_out += sum(map(len, frames))

    def close(self) -> None:
        super().close()
        with _SOURCES_LOCK:
            _SOURCES.get(self.cid, {}).pop(id(self), None)

    def frames(self, data: bytes, terminated: bool = False) -> list[bytes]:
        pkt = e131.data_packet(self.cid, self.source_name, self.universe, self.sequence,
                               data, priority=self.priority, preview=self.preview,
                               terminated=terminated)
        self.sequence = (self.sequence + 1) & 0xFF
        return [pkt]

    def final_frames(self) -> list[bytes]:
        return [self.frames(bytes(self.live), terminated=True)[0] for _ in range(3)]


class ArtnetBus(NetDmxBus):
    """An Art-Net 4 output of one universe: ``artnet:HOST[:PORT]?universe=PORT_ADDRESS``.

    Art-Net has no stream termination, and a node drops an ArtDmx whose sequence is behind
    the last it saw: the sequence therefore carries on from run to run (kept in the state
    directory, ``$LAMPRIG_STATE_DIR``, one small file per destination and Port-Address)."""

    default_port = artnet.PORT
    keepalive_s = 2.0

    def __init__(self, url: BusUrl) -> None:
        self.sync = bool(url.options.get("sync", 0))
        super().__init__(url)
        self.sequence = self._load_sequence()

    def _seq_file(self) -> Path:
        from rig.journal import state_dir

        key = re.sub(r"[^A-Za-z0-9.-]+", "_", f"{self.host}_{self.port}_{self.universe}")
        return state_dir() / f"artnet-seq-{key}"

    def _load_sequence(self) -> int:
        try:
            return int(self._seq_file().read_text().strip()) % 256
        except (OSError, ValueError):
            return 0

    def close(self) -> None:
        super().close()
        try:
            f = self._seq_file()
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(str(self.sequence))
        except OSError:
            pass  # the next run starts at 1; a node may then drop up to 128 frames

    def setup_socket(self) -> None:
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)

    def frames(self, data: bytes) -> list[bytes]:
        self.sequence = self.sequence % 255 + 1  # 1..255; 0 would switch sequencing off
        out = [artnet.art_dmx(self.universe, self.sequence, data)]
        return out + ([artnet.art_sync()] if self.sync else [])
