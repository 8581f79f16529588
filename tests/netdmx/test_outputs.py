"""sACN and Art-Net outputs against independent implementations, values derived by hand.

The cue: wash (Robe Robin 600 LEDWash, mode "3rd", 15 channels at 1) level 0.6, cone 20°,
aimed 30° off its yoke axis at pan +45° from home; fresnel (ARRI L7-C, "P04: RGBW 8bit")
level 0.6. Both have colour (1, 0.5, 0.25).

By hand from the profiles:
- Pan 0..450° over 0..65535 (16-bit, coarse then fine): home 225° + 45° = 270° → 0.6 ·
  65535 = 39321 = 0x9999 → 153, 153. Tilt 0..300°: 150° + 30° = 180° → 0.6 → 153, 153.
- Pan/Tilt Speed, Special Functions, CTC, Virtual Color Wheel: default 0; Shutter 255.
- Colour (1, 0.5, 0.25) with a White emitter: W = 0.25 → 63.75 → 64; R = 0.75 → 191.25 →
  191; G = 0.25 → 64; B = 0.
- Zoom (8-bit in mode 3rd) 15..63° full angle: cone 20° → 40° → 25/48 · 255 = 132.8 → 133.
- Dimmer 0.6 · 255 = 153.
"""

from __future__ import annotations

import math
import socket
import time

import pytest

from rig.apply import Options, apply_settings
from rig.config import load_config
from rig.devices import e131
from rig.settings import parse_settings
from tests.netdmx.conftest import artnet_bound, capture, drain, sacn_root, write_config

sacn = pytest.importorskip("sacn")
stupid = pytest.importorskip("stupidArtnet")

C30, S30, R2 = math.cos(math.radians(30)), 0.5, math.sqrt(0.5)
# n = (0, 0, -1), e1 = (1, 0, 0), e2 = n × e1 = (0, -1, 0)
AIM = (S30 * R2, -S30 * R2, -C30)
CUE = {"wash": {"level": 0.6, "cone_deg": 20.0, "aim": list(AIM)},
       "fresnel": {"level": 0.6}}
WASH = [153, 153, 153, 153, 0, 0, 191, 64, 0, 64, 0, 0, 133, 255, 153]
FRESNEL = [153, 191, 64, 0, 64]


def apply_cue(cfg, cue=CUE, **kw):
    """Apply ``cue``; no wait for the moving head's motors (tests/netdmx/test_cues_blackout.py
    tests the wait): these tests are about the packets."""
    settings = parse_settings({"lamps": cue}, "<cue>", cfg.scene)
    return apply_settings(cfg.patch, cfg.scene, settings, Options(**{"wait": False, **kw}))


def sacn_data(packets: list[bytes]) -> list[bytes]:
    """The E1.31 data packets among ``packets`` (not universe discovery)."""
    return sacn_root(packets, 0x04)  # VECTOR_ROOT_E131_DATA, E1.31 Table 4-1


def test_sacn_packets_decoded_by_the_sacn_library(tmp_path, ports):
    sp, ap = ports
    rx = capture(sp)
    try:
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=7&priority=150",
                                       f"artnet:127.0.0.1:{ap}?universe=0"))
        res = apply_cue(cfg)
        assert res.success, res.message
        first = sacn_data(drain(rx))
        res2 = apply_cue(cfg)  # a second run: the same CID
        second = sacn_data(drain(rx))
    finally:
        rx.close()
    pkts = [sacn.DataPacket.make_data_packet(p) for p in first]
    assert len(pkts) >= 4  # the cue, then three stream-terminated packets
    cue = pkts[0]
    assert cue.universe == 7 and cue.priority == 150 and cue.sourceName == "lamprig"
    assert list(cue.dmxData[:15]) == WASH and not any(cue.dmxData[15:])
    assert not cue.option_PreviewData and not cue.option_StreamTerminated
    assert [p.option_StreamTerminated for p in pkts[-3:]] == [True] * 3
    seqs = [p.sequence for p in pkts]
    assert seqs == [(seqs[0] + i) % 256 for i in range(len(seqs))]
    cid = tuple(e131.stable_cid("lamprig", socket.gethostname()))
    assert res2.success and all(tuple(p.cid) == cid for p in pkts)
    assert tuple(sacn.DataPacket.make_data_packet(second[0]).cid) == cid


def test_sacn_receiver_gets_the_cue_and_preview_flag(tmp_path, ports):
    sp, ap = ports
    got: list = []
    receiver = sacn.sACNreceiver(bind_address="127.0.0.1", bind_port=sp)
    receiver.register_listener("universe", lambda p: got.append(p), universe=3)
    receiver.start()
    try:
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=3&preview=1",
                                       f"artnet:127.0.0.1:{ap}?universe=0"))
        assert apply_cue(cfg).success
        deadline = time.monotonic() + 20
        while not got and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        receiver.stop()
    assert got, "the sacn library's receiver got nothing"
    assert list(got[0].dmxData[:15]) == WASH and got[0].option_PreviewData


def test_artnet_decoded_by_stupidartnet(tmp_path, ports):
    sp, ap = ports
    server = stupid.StupidArtnetServer(port=ap)
    try:
        uid = server.register_listener(universe=0)
        artnet_bound(server, ap)
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=1",
                                       f"artnet:127.0.0.1:{ap}?universe=0"))
        assert apply_cue(cfg).success
        deadline = time.monotonic() + 20
        while not server.get_buffer(uid) and time.monotonic() < deadline:
            time.sleep(0.02)
        buf = list(server.get_buffer(uid))
    finally:
        server.close()
    assert buf[:5] == FRESNEL and not any(buf[5:])


def test_artnet_port_address_sequence_and_sync(tmp_path, ports):
    sp, ap = ports
    rx = capture(ap)
    try:
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=1",
                                       f"artnet:127.0.0.1:{ap}?universe=4660&sync=1"))
        assert apply_cue(cfg).success
        pkts = drain(rx)
    finally:
        rx.close()
    dmx = pkts[0]
    # by hand: ID, OpCode 0x5000 low byte first, ProtVer 0 14, Sequence 1, Physical 0,
    # SubUni 0x34, Net 0x12 (Port-Address 4660 = 0x1234), Length 512 = 0x02 0x00
    assert dmx[:18] == b"Art-Net\x00\x00\x50\x00\x0e\x01\x00\x34\x12\x02\x00"
    assert list(dmx[18:23]) == FRESNEL and len(dmx) == 18 + 512
    assert pkts[1] == b"Art-Net\x00\x00\x52\x00\x0e\x00\x00"  # ArtSync after the ArtDmx


def test_dry_run_lists_held_channels_and_sends_nothing(tmp_path, ports):
    sp, ap = ports
    rx = capture(sp)
    try:
        cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=7",
                                       f"artnet:127.0.0.1:{ap}?universe=0"))
        res = apply_cue(cfg, dry_run=True)
        rx.settimeout(0.5)
        with pytest.raises(TimeoutError):
            rx.recv(2048)
    finally:
        rx.close()
    text = "\n".join(res.requests)
    assert f"ch 1..15 = {WASH}" in text
    assert text.count("Shutter / Strobe = 255") == 1 and "Virtual Color Wheel = 0" in text
    assert "sACN" in text and "ArtDmx" in text


def test_aim_out_of_reach_and_zoom_out_of_range_refused(tmp_path, ports):
    sp, ap = ports
    cfg = load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=7",
                                   f"artnet:127.0.0.1:{ap}?universe=0"))
    from rig.errors import LimitError

    with pytest.raises(LimitError, match="cone_deg.*outside the fixture's range 15..63"):
        apply_cue(cfg, {"wash": {"cone_deg": 40.0}})
    with pytest.raises(LimitError, match="aim.*outside the yoke's reach"):
        apply_cue(cfg, {"wash": {"aim": [0.0, 0.0, 1.0]}})  # tilt 180° off axis: max is 150°


def test_multicast_destination_by_hand():
    from rig.devices import parse_url
    from rig.devices.netdmx import SacnBus

    assert e131.multicast_group(1) == "239.255.0.1"
    assert e131.multicast_group(63999) == "239.255.249.255"  # 63999 = 249 · 256 + 255
    bus = SacnBus(parse_url("sacn:multicast?universe=258"))
    try:
        assert bus.dest == ("239.255.1.2", 5568)
    finally:
        bus.close()  # nothing was sent: no termination packets either
    assert bus.stats.requests == 0
