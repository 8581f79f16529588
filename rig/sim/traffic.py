"""The simulators' traffic log: every request and reply as one JSON line.

Each line is an object: ``t`` (wall-clock time [s] since the epoch, when the request arrived
or the reply went out; a reply's line is written just before its bytes, so a client that
has the reply finds it logged), ``bus`` (the listener's URL), ``dir`` ("request" or "reply"),
``unit``, ``fc`` (the function code byte of that frame; 0x80 set on an exception reply),
``bytes`` (the whole frame as hex: MBAP header and PDU on TCP, unit, PDU and CRC on RTU),
``injected`` (the faults that acted on it, e.g. ``["drop_replies"]``; empty when none) and,
on replies, ``sent`` (false when a fault swallowed it: the bytes are what would have gone);
an RTU frame that failed its CRC check is a request line with ``"bad_crc": true`` (not acted
on; ``unit`` and ``fc`` are its first two bytes, whatever they are).
Lines are flushed as written, so a test may read the file while the simulator runs.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path


class TrafficLog:
    """A JSON-lines file shared by every listener of one simulated rig (thread-safe)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = self.path.open("w", encoding="utf-8")
        self._lock = threading.Lock()

    def record(self, bus: str, direction: str, unit: int, frame: bytes, fc: int,
               injected: list[str], *, sent: bool = True, t: float | None = None,
               bad_crc: bool = False) -> None:
        """Write one line (see the module's description of the fields)."""
        line: dict[str, object] = {
            "t": round(time.time() if t is None else t, 6), "bus": bus, "dir": direction,
            "unit": unit, "fc": fc, "bytes": frame.hex(), "injected": injected}
        if direction == "reply":
            line["sent"] = sent
        if bad_crc:
            line["bad_crc"] = True
        with self._lock:
            if not self._file.closed:
                self._file.write(json.dumps(line) + "\n")
                self._file.flush()

    def close(self) -> None:
        with self._lock:
            self._file.close()
