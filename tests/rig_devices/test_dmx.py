"""DMX: Enttec framing by hand, the widget's parser, 8/16-bit channels, periodic refresh."""

from __future__ import annotations

import os
import time

from rig.devices import open_bus
from rig.devices.dmx import dmx_packet, enttec_frame


def until(cond, what: str, timeout: float = 30.0) -> None:
    """Wait for the widget's thread (its own schedule): cond() holds, else AssertionError."""
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.01)


def test_enttec_frame_by_hand():
    assert enttec_frame(6, b"\x00\x10\x20") == bytes([0x7E, 6, 3, 0, 0x00, 0x10, 0x20, 0xE7])
    pkt = dmx_packet(bytes(512))
    # 513 data bytes (start code + 512): length LSB 0x01, MSB 0x02
    assert pkt[:5] == bytes([0x7E, 6, 0x01, 0x02, 0x00]) and pkt[-1] == 0xE7
    assert len(pkt) == 5 + 513


def test_widget_parses_frames_and_ignores_garbage(widget):
    fd = os.open(widget.path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, b"\x55\x55" + enttec_frame(6, b"\x00\x07\x08")
                 + enttec_frame(6, b"\xcc\x09")  # not start code 0 (e.g. RDM): ignored
                 + enttec_frame(3, b""))  # another label: counted as not a DMX packet
        # the last frame is parsed last: once it is counted, so is everything before it
        until(lambda: widget.bad >= 2, "the widget to count the garbage and the label 3 frame")
    finally:
        os.close(fd)
    assert widget.channel(1) == 7 and widget.channel(2) == 8 and widget.channel(3) == 0
    assert widget.packets == 1 and widget.bad >= 2


def test_bus_refreshes_the_universe_periodically(widget):
    bus = open_bus(f"dmx:{widget.path}?refresh=0.1", "dmx")
    try:
        bus.stage(10, bytes([0x12, 0x34]))  # a 16-bit channel: coarse 0x12, fine 0x34
        bus.commit(10, 2)
        bus.flush()
        until(lambda: widget.packets >= 4, "the flush and 3 refreshes")
    finally:
        bus.close()
    assert widget.channel(10) == 0x12 and widget.channel(11) == 0x34
    gaps = [b - a for a, b in zip(widget.times, widget.times[1:], strict=False)]
    assert max(gaps) < 0.5  # far inside the ~1 s receivers allow


def test_staged_channels_are_not_sent_before_commit(widget):
    bus = open_bus(f"dmx:{widget.path}?refresh=0.05", "dmx")
    try:
        bus.stage(1, bytes([200]))
        until(lambda: widget.packets >= 2, "two refreshes while the channel is staged")
        assert widget.channel(1) == 0
        bus.commit(1, 1)
        bus.flush()
        until(lambda: widget.channel(1) == 200, "the committed channel at the widget")
    finally:
        bus.close()
