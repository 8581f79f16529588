"""A simulated Enttec DMX USB Pro–style widget on a pseudo-terminal.

It parses the widget's serial messages — 0x7E, label, length LSB, length MSB, data, 0xE7 —
and keeps the DMX universe the last "Output Only Send DMX Packet" (label 6) carried: data[0]
is the start code (0x00 for dimmer data), then up to 512 channel bytes. Malformed messages
are counted and ignored. Tests read :attr:`universe`, :attr:`packets` and :attr:`times`.
"""

from __future__ import annotations

import os
import select
import threading
import time

from rig.sim.pty import PtyDevice

SOM, EOM, LABEL_SEND_DMX = 0x7E, 0xE7, 6


class PtyDmxWidget(PtyDevice):
    """The widget end of a pty; the controller opens :attr:`path` with pyserial."""

    thread_name = "dmx-sim"

    def __init__(self) -> None:
        super().__init__()
        self.universe = bytearray(512)
        self.packets = 0
        self.bad = 0
        self.times: list[float] = []
        self.lock = threading.Lock()

    def channel(self, ch: int) -> int:
        """Value [0..255] of DMX channel ``ch`` (1-based)."""
        with self.lock:
            return self.universe[ch - 1]

    def _run(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            while True:
                if SOM not in buf:
                    buf.clear()
                    break
                start = buf.index(SOM)
                if start:
                    self.bad += 1
                    del buf[:start]
                if len(buf) < 4:
                    break
                n = buf[2] | buf[3] << 8
                if n > 600:
                    self.bad += 1
                    del buf[:1]
                    continue
                if len(buf) < 5 + n:
                    break
                label, data, end = buf[1], bytes(buf[4:4 + n]), buf[4 + n]
                del buf[:5 + n]
                if end != EOM:
                    self.bad += 1
                    continue
                self._message(label, data)

    def _message(self, label: int, data: bytes) -> None:
        if label != LABEL_SEND_DMX or not data or len(data) > 513:
            self.bad += 1
            return
        if data[0] != 0x00:  # not dimmer data (e.g. RDM); ignored
            return
        with self.lock:
            ch = data[1:]
            self.universe[:len(ch)] = ch
            self.packets += 1
            self.times.append(time.monotonic())
