"""The DMX listener and the ``truth=`` option through the plugin, as a user would use them:
a DMX USB Pro frame written to the widget's pty with pyserial shows in ``dmx()``; a truth
that is not the same rig is refused with its one-line reason."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import serial

STUDIO = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"
OTHER_RIG = Path(__file__).with_name("nine_nodes.toml")


def enttec_send_dmx(channels: bytes) -> bytes:
    """An Enttec DMX USB Pro "Output Only Send DMX Packet": 0x7E, label 6, length (LSB
    first) of start code + channels, the start code 0 and the channels, 0xE7."""
    data = b"\x00" + channels
    return bytes([0x7E, 6, len(data) & 0xFF, len(data) >> 8]) + data + b"\xE7"


def test_a_dmx_frame_reaches_the_widget(lamp_rig_sim):
    rig = lamp_rig_sim(STUDIO, listen=["dmx"])
    assert rig.dmx_pty and rig.addresses == {"dmx": rig.dmx_pty} and rig.port is None
    with serial.Serial(rig.dmx_pty, 250000, timeout=1) as port:
        port.write(enttec_send_dmx(bytes([0, 0, 200, 17])))
        port.flush()
    deadline = time.monotonic() + 30
    while rig.dmx()[:4] != [0, 0, 200, 17]:
        assert time.monotonic() < deadline, rig.dmx()[:4]
        time.sleep(0.05)
    assert len(rig.dmx()) == 512


def test_truth_reaches_the_simulator(lamp_rig_sim):
    with pytest.raises(Exception, match="is not a truth of the same rig") as exc:
        lamp_rig_sim(STUDIO, listen="modbus-tcp", truth=OTHER_RIG)
    assert "\n" not in str(exc.value)
