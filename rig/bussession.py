"""One controller's session on the rig's buses: every bus's lock held from the session's
start to its end (:func:`rig.buslock.session_locks`) and one open handle per Modbus line,
shared by the session's applies (:mod:`rig.apply`) and its light-sensor reads
(:mod:`rig.sensors`), as the lamps of one apply share theirs.

A calibration's measurement (`rig calibrate --measure`) and a closed loop (`rig run
--closed-loop`) work the rig in turns: set a cue, read the sensors, set the next cue. With a
handle of their own the sensor reads would be a second master on the line: a reply that
came late to one handle could be read by the other, and the RTU silence t3.5 between frames
is kept per handle only. With one session nothing else on this host — another process or
another thread — can send on the session's buses until it ends (they are refused with the
holder named, nothing sent), and every frame on a line goes through one handle, in turn.

Sessions nest (a sensor reader opened inside a measurement joins it); a handle opened by an
inner session is closed when that session ends, a handle of the outer one is left open.
"""

from __future__ import annotations

import threading
from contextlib import ExitStack
from typing import Any

from rig.buslock import session_locks
from rig.devices import open_bus
from rig.devices.base import Bus

_current = threading.local()


class BusSession:
    """``with BusSession(urls, what):`` holds the locks of ``urls`` and shares the Modbus
    handles opened through :func:`shared_bus` on this thread (see the module docstring);
    ``what`` names the holder in a refused controller's message."""

    def __init__(self, urls: list[str], what: str) -> None:
        self.urls, self.what = list(urls), what
        self.open: dict[tuple, Bus] = {}
        self.mine: list[tuple] = []
        self.outer: BusSession | None = None
        self._stack = ExitStack()

    def __enter__(self) -> BusSession:
        self._stack.enter_context(session_locks(self.urls, self.what))
        self.outer = getattr(_current, "session", None)
        if self.outer is not None:
            self.open = self.outer.open
        _current.session = self
        return self

    def __exit__(self, *exc: object) -> None:
        _current.session = self.outer
        try:
            for key in self.mine:
                bus = self.open.pop(key, None)
                if bus is not None:
                    try:
                        bus.close()
                    except Exception:  # noqa: BLE001 - closing is best effort
                        pass
        finally:
            self._stack.close()

    def bus(self, url: str, kind: str, **kw: Any) -> Bus:
        key = (url, kind, tuple(sorted(kw.items())))
        if key not in self.open:
            self.open[key] = open_bus(url, kind, **kw)
            self.mine.append(key)
        return self.open[key]


def shared_bus(url: str, kind: str, **kw: Any) -> Bus | None:
    """The Modbus handle on ``url`` that this thread's session shares (opened on first
    use), or None outside a session (and for DMX, whose universes each apply seeds)."""
    s = getattr(_current, "session", None)
    if s is None or kind != "modbus":
        return None
    return s.bus(url, kind, **kw)


def is_shared(bus: Bus) -> bool:
    """Whether ``bus`` belongs to this thread's session (so its user must not close it)."""
    s = getattr(_current, "session", None)
    return s is not None and any(b is bus for b in s.open.values())
