"""Register map, word encoding, block grouping and CRC against hand-derived values."""

from __future__ import annotations

import pytest

from rig.regmap import blocks, decode, encode, load_regmap
from rig.sim.rtu import crc16, request_length, with_crc


def test_map_loads_with_contiguous_tables():
    rm = load_regmap()
    assert rm.n_holding == 26 and rm.n_input == 20
    assert rm.h("commit") == 9 and rm.i("commit_seq") == 13
    assert rm.device_id == 0x4C4E  # 'LN'
    assert rm.motors == ("door_x_min", "door_x_max", "door_y_min", "door_y_max", "cone")


@pytest.mark.parametrize("value,type_,word", [
    (0, "u16", 0), (65535, "u16", 0xFFFF), (-1, "s16", 0xFFFF), (-32768, "s16", 0x8000),
    (32767, "s16", 0x7FFF), (-9000, "s16", 56536),
])
def test_encode_decode(value, type_, word):
    assert encode(value, type_) == word
    assert decode(word, type_) == value


@pytest.mark.parametrize("value,type_", [(65536, "u16"), (-1, "u16"), (32768, "s16")])
def test_encode_refuses_out_of_range(value, type_):
    with pytest.raises(ValueError):
        encode(value, type_)


def test_blocks_group_contiguous_and_split_at_123():
    assert blocks({5: 1, 0: 9, 1: 8, 2: 7}) == [(0, [9, 8, 7]), (5, [1])]
    big = blocks({a: a for a in range(130)})
    assert [(s, len(w)) for s, w in big] == [(0, 123), (123, 7)]


def test_crc_of_the_classic_read_request():
    # 01 03 00 00 00 0A is sent as ... C5 CD (Modbus over Serial Line guide example)
    assert with_crc(bytes.fromhex("01030000000A")).hex() == "01030000000ac5cd"
    assert crc16(b"") == 0xFFFF


def test_request_length_by_function_code():
    assert request_length(bytes.fromhex("0103")) == 8
    assert request_length(bytes.fromhex("011000000002")) is None  # byte count not yet seen
    assert request_length(bytes.fromhex("01100000000204")) == 13
    assert request_length(bytes.fromhex("012b")) == 0  # unknown: ends at a silence
    assert request_length(bytes.fromhex("ff0103"), 1) == 8  # from an offset (after noise)
