"""DMX512 through an Enttec DMX USB Pro–compatible widget over pyserial: ``dmx:/dev/ttyUSB1``.

Widget message: 0x7E, label, data length LSB, MSB, data, 0xE7. Label 6 ("Output Only Send
DMX Packet") carries the start code 0x00 and then the channel bytes (here always all 512).
DMX has no read-back: receivers treat more than about a second of silence as signal loss, so
the universe is resent every ``refresh`` seconds (default 0.5 s) by a background thread, and
at once on :meth:`flush`.
"""

from __future__ import annotations

import threading

import serial

from rig.devices import BusUrl
from rig.devices.base import DmxBus
from rig.errors import BusError

SOM, EOM, LABEL_SEND_DMX = 0x7E, 0xE7, 6


def enttec_frame(label: int, data: bytes) -> bytes:
    """One widget message: 0x7E, label, length LSB, length MSB, data, 0xE7."""
    n = len(data)
    return bytes([SOM, label, n & 0xFF, n >> 8]) + bytes(data) + bytes([EOM])


def dmx_packet(universe: bytes) -> bytes:
    """The label-6 message sending ``universe`` (≤ 512 channel bytes) with start code 0."""
    return enttec_frame(LABEL_SEND_DMX, b"\x00" + bytes(universe))


class EnttecDmxBus(DmxBus):
    """An Enttec DMX USB Pro on a serial port (the widget's USB serial; baud is irrelevant)."""

    def __init__(self, url: BusUrl) -> None:
        super().__init__(url)
        self.refresh = float(url.options.get("refresh", 0.5))
        try:
            self.port = serial.Serial(url.target, 115200, timeout=0.1, write_timeout=1.0)
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"cannot open DMX widget port {url.target}: {exc}",
                           device=self.name) from None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._refresh, name=f"dmx {url.target}",
                                        daemon=True)
        self._thread.start()

    def _send(self) -> None:
        frame = dmx_packet(self.live)
        with self._lock:
            try:
                self.port.write(frame)
                self.port.flush()
            except (serial.SerialException, OSError) as exc:
                raise BusError(f"DMX widget write failed: {exc}", device=self.name) from None
        self.stats.requests += 1
        self.stats.bytes_out += len(frame)

    def _refresh(self) -> None:
        while not self._stop.wait(self.refresh):
            try:
                self._send()
            except BusError:
                self.stats.failures += 1

    def flush(self) -> None:
        self._send()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.port.close()
