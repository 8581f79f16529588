"""sACN universe discovery (E1.31 §8) and multicast on the wire, loopback only.

Discovery packets are decoded by the `sacn` library
(``UniverseDiscoveryPacket.make_universe_discovery_packet``) and checked by hand against
E1.31 Table 4-3: root vector 0x00000008 at 18, framing vector 0x00000002 at 40, universe
discovery vector 0x00000001 at 114, page and last page at 118 and 119, then the sorted
universes, 2 bytes each, big-endian. Multicast goes out of 127.0.0.1 with TTL 0 (it never
leaves the host) and IP_MULTICAST_LOOP; the receiving sockets are bound to the group
addresses and joined on 127.0.0.1.
"""

from __future__ import annotations

import socket
import time

import pytest

from rig.config import load_config
from rig.devices import e131, parse_url
from rig.devices.netdmx import SacnBus
from tests.netdmx.conftest import capture, drain, sacn_root, write_config
from tests.netdmx.test_outputs import WASH, apply_cue, sacn_data

sacn = pytest.importorskip("sacn")
UDP = pytest.importorskip("sacn.messages.universe_discovery").UniverseDiscoveryPacket


def _discovery(packets: list[bytes]) -> list[bytes]:
    return sacn_root(packets, 0x08)  # VECTOR_ROOT_E131_EXTENDED, E1.31 Table 4-1


def test_apply_sends_universe_discovery_decoded_by_the_sacn_library(tmp_path, ports):
    sp, ap = ports
    rx = capture(sp)
    try:
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=7",
                                       f"artnet:127.0.0.1:{ap}?universe=0"))
        assert apply_cue(cfg).success
        pkts = drain(rx)
    finally:
        rx.close()
    disc = _discovery(pkts)
    assert len(disc) == 1 and sacn_data(pkts)  # one per 10 s, beside the data
    d = disc[0]
    assert len(d) == 122 and d[40:44] == b"\x00\x00\x00\x02" and d[108:112] == bytes(4)
    assert d[114:118] == b"\x00\x00\x00\x01" and d[118:122] == b"\x00\x00\x00\x07"
    got = UDP.make_universe_discovery_packet(d)
    assert got.universes == (7,) and got.sourceName == "lamprig"
    assert tuple(got.cid) == tuple(e131.stable_cid("lamprig", socket.gethostname()))


def test_discovery_lists_every_universe_of_the_source_and_repeats_after_the_interval():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    port = rx.getsockname()[1]
    a = SacnBus(parse_url(f"sacn:127.0.0.1:{port}?universe=12&discovery=1"))
    b = SacnBus(parse_url(f"sacn:127.0.0.1:{port}?universe=3&discovery=1"))
    try:
        a.flush()
        b.flush()  # the same source (CID), within the interval: no second list
        # (1 s, not 0.2 s: a loaded machine can stall that long between the two flushes)
        time.sleep(1.1)  # now past the 1 s interval
        b.periodic()
        pkts = drain(rx)
    finally:
        a.close()
        b.close()
        rx.close()
    lists = [UDP.make_universe_discovery_packet(p).universes for p in _discovery(pkts)]
    assert lists[:2] == [(3, 12), (3, 12)]  # sorted, both universes, twice in 1.1 s
    assert len(lists) == 2


def _group_socket(group: str, port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind((group, port))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                 socket.inet_aton(group) + socket.inet_aton("127.0.0.1"))
    return s


def test_multicast_on_loopback_decoded_by_the_sacn_library(tmp_path, ports):
    sp, ap = ports
    try:
        data_rx = _group_socket("239.255.0.9", sp)  # universe 9 = 0 · 256 + 9
        disc_rx = _group_socket("239.255.250.214", sp)  # universe 64214 = 250 · 256 + 214
    except OSError as exc:  # no multicast route at all on this host
        pytest.skip(f"cannot join a multicast group on 127.0.0.1: {exc}")
    try:
        cfg = load_config(write_config(
            tmp_path, f"sacn:multicast:{sp}?universe=9&iface=127.0.0.1&ttl=0",
            f"artnet:127.0.0.1:{ap}?universe=0"))
        assert apply_cue(cfg).success
        data, disc = sacn_data(drain(data_rx)), _discovery(drain(disc_rx))
    finally:
        data_rx.close()
        disc_rx.close()
    cue = sacn.DataPacket.make_data_packet(data[0])
    assert cue.universe == 9 and list(cue.dmxData[:15]) == WASH
    assert UDP.make_universe_discovery_packet(disc[0]).universes == (9,)
