"""rig.sim.rtu.RtuFramer against the obvious reference: the firmware's rule written out
(try every offset after every byte, firmware/src/modbus_rtu.c), on random streams of
requests, noise and fragments; and the silence and overrun rules by hand."""

from __future__ import annotations

import random

from rig.sim.rtu import ADU_MAX, RtuFramer, crc_ok, request_length, with_crc


def reference_length_rule(buf: bytearray) -> int | None:
    """The first offset from which buf is one whole request with a good CRC."""
    for k in range(len(buf) - 3):
        if buf[k] > 247:
            continue
        want = request_length(buf, k)
        if want and k + want == len(buf) and crc_ok(buf[k:]):
            return k
    return None


REQUESTS = [with_crc(bytes.fromhex(h)) for h in (
    "010300000001", "0110000000010200ff", "0106000c0002", "010800001234", "01070000",
    "011700000001000000010200ff", "010f00000008010f", "0116000000ff0000")]
NOISE = [0x00, 0x01, 0x03, 0x04, 0x06, 0x08, 0x0F, 0x10, 0x17, 0xF8, 0xFF]


def test_framer_matches_the_exhaustive_rule_on_random_streams():
    rnd = random.Random(11)
    frames = 0
    for _ in range(2000):
        stream = bytearray()
        for _ in range(rnd.randint(1, 5)):
            if rnd.random() < 0.5:
                stream += bytes(rnd.choice(NOISE) for _ in range(rnd.randint(0, 12)))
            else:
                req = rnd.choice(REQUESTS)
                stream += req[:rnd.randint(1, len(req))] if rnd.random() < 0.2 else req
        framer, ref = RtuFramer(), bytearray()
        for b in stream:
            if len(ref) == ADU_MAX:
                del ref[0]
            ref.append(b)
            k = reference_length_rule(ref)
            got = framer.feed(bytes([b]))
            assert got == ([] if k is None else [bytes(ref[k:])]), stream.hex()
            if k is not None:
                ref.clear()
                frames += 1
    assert frames > 2000  # requests were found, not only noise


def test_silence_ends_a_frame_and_drops_what_is_not_one():
    framer = RtuFramer()
    read_exc_status = with_crc(bytes.fromhex("01070000"))[:-2]  # no CRC: not a frame
    assert framer.feed(read_exc_status) == [] and framer.silence() is None
    unknown = with_crc(bytes.fromhex("012b0e0100"))  # unknown length: ends at the silence
    assert framer.feed(unknown) == [] and framer.silence() == unknown
    assert not framer.pending


def test_a_run_past_the_longest_frame_is_never_one():
    framer = RtuFramer()
    too_long = with_crc(bytes.fromhex("01100000007cf8") + bytes(248))  # 257 bytes
    assert len(too_long) == ADU_MAX + 1
    assert framer.feed(too_long) == [] and framer.silence() is None
    ok = with_crc(bytes.fromhex("012b0e0100"))
    assert framer.feed(ok) == [] and framer.silence() == ok  # the line recovers
