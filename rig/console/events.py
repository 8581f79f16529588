"""The console's log: everything sent to the rig and every device fault, with times.

A ring of the newest :data:`KEEP` entries, each numbered (``seq``) so that a page asks only
for what it has not seen (``GET /api/log?since=N``). Entries: ``seq``, ``t`` (UTC, ISO 8601,
milliseconds), ``kind`` ("sent", "fault", "info", "error"), ``message``.
"""

from __future__ import annotations

import datetime as dt
import threading
from collections import deque
from typing import Any

KEEP = 2000


class EventLog:
    """Thread-safe ring of log entries; ``on_entry`` is called after each (for pushes)."""

    def __init__(self, keep: int = KEEP) -> None:
        self._entries: deque[dict[str, Any]] = deque(maxlen=keep)
        self._lock = threading.Lock()
        self.seq = 0
        self.on_entry = None

    def add(self, kind: str, message: str) -> dict[str, Any]:
        now = dt.datetime.now(dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")
        with self._lock:
            self.seq += 1
            entry = {"seq": self.seq, "t": now, "kind": kind, "message": message}
            self._entries.append(entry)
        if self.on_entry is not None:
            self.on_entry()
        return entry

    def since(self, seq: int = 0, limit: int = 500) -> list[dict[str, Any]]:
        """The entries after ``seq`` (the newest ``limit`` of them), oldest first."""
        with self._lock:
            out = [e for e in self._entries if e["seq"] > seq]
        return out[-limit:]
