"""Fault injection for the simulated lamp nodes, set from tests (or `rig sim`).

A :class:`Faults` object belongs to one simulated node; the servers (RTU on a pty, TCP via
pymodbus) consult it for every request addressed to that node. Counters count down: e.g.
``drop_replies = 2`` loses the next two replies (the requests are still acted on, as when a
reply is lost on the line).
"""

from __future__ import annotations

import random
import threading
from dataclasses import dataclass, field


@dataclass
class Faults:
    """What goes wrong next.

    ``drop_replies``: act on the next N requests but send no reply (``drop_fc``: only
    requests of that function code count).
    ``drop_requests``: ignore the next N requests entirely (lost on the line).
    ``delay_s`` [s]: add this to every reply (a slow node; beyond the client timeout = no reply),
    or to the next ``delay_count`` replies only.
    ``corrupt_crc``: the next N replies carry a wrong CRC (RTU only; the client must discard).
    ``exception`` / ``exception_count``: answer the next N requests with this Modbus exception
    code (e.g. 6 busy, 4 device failure) without acting on them; ``exception_fc`` limits it
    to one function code.
    ``disconnect_after``: after N more requests the node goes away (RTU: silent; TCP: the
    server closes the connection) until :meth:`reconnect`.
    ``gate`` (TCP): an event a reply waits for after the request was acted on (``gate_fc``:
    only replies to that function code), so a test holds a controller at a chosen request.
    ``stall``: names of motors (``door_x_min``, ..., ``cone``) that do not move when commanded
    and latch their stall fault.
    ``drop_rate``: each reply is lost with this probability (after the counted faults), drawn
    from ``rng`` (seeded by :func:`rig.sim.fault_spec.apply_spec`) for soak tests;
    ``drop_request_rate``: each request is lost on the way with this probability (not acted
    on, no reply), drawn from ``request_rng``.

    :meth:`classify` and :meth:`reply_fate` also say which fault acted (the traffic log's
    ``injected``); :meth:`on_request` and :meth:`on_reply` give the verdict alone.
    """

    drop_replies: int = 0
    drop_fc: int | None = None
    drop_requests: int = 0
    delay_s: float = 0.0
    delay_count: int | None = None
    corrupt_crc: int = 0
    exception: int | None = None
    exception_count: int = 0
    exception_fc: int | None = None
    disconnect_after: int | None = None
    stall: set[str] = field(default_factory=set)
    drop_rate: float = 0.0
    rng: random.Random = field(default_factory=random.Random, repr=False)
    drop_request_rate: float = 0.0
    request_rng: random.Random = field(default_factory=random.Random, repr=False)
    gate: threading.Event | None = None
    gate_fc: int | None = None
    disconnected: bool = False
    requests_seen: int = 0
    last_fc: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def on_request(self, function_code: int) -> str:
        """Classify the next request: "ok", "silent" (no action, no reply), "exception"."""
        return self.classify(function_code)[0]

    def classify(self, function_code: int) -> tuple[str, str | None]:
        """The verdict of :meth:`on_request` and the fault that made it (None: none):
        "disconnected", "disconnect_after", "drop_requests", "drop_request_rate" or
        "exception"."""
        with self._lock:
            self.requests_seen += 1
            self.last_fc = function_code
            if self.disconnected:
                return "silent", "disconnected"
            if self.disconnect_after is not None:
                if self.disconnect_after <= 0:
                    self.disconnected = True
                    return "silent", "disconnect_after"
                self.disconnect_after -= 1
            if self.drop_requests > 0:
                self.drop_requests -= 1
                return "silent", "drop_requests"
            if self.drop_request_rate > 0 and self.request_rng.random() < self.drop_request_rate:
                return "silent", "drop_request_rate"
            if self.exception is not None and self.exception_count > 0 and (
                    self.exception_fc is None or self.exception_fc == function_code):
                self.exception_count -= 1
                return "exception", "exception"
            return "ok", None

    def on_reply(self) -> str:
        """What happens to a reply: "send", "drop" or "corrupt"."""
        return self.reply_fate()[0]

    def reply_fate(self) -> tuple[str, str | None]:
        """The fate of :meth:`on_reply` and the fault behind it: "drop_replies",
        "drop_rate", "corrupt_crc" (None: sent as it is)."""
        with self._lock:
            if self.drop_replies > 0 and self.drop_fc in (None, self.last_fc):
                self.drop_replies -= 1
                return "drop", "drop_replies"
            if self.drop_rate > 0 and self.rng.random() < self.drop_rate:
                return "drop", "drop_rate"
            if self.corrupt_crc > 0:
                self.corrupt_crc -= 1
                return "corrupt", "corrupt_crc"
            return "send", None

    def update(self, values: dict[str, object]) -> None:
        """Set the given fields at once (a fault spec, already checked)."""
        with self._lock:
            for name, value in values.items():
                setattr(self, name, value)

    def reply_delay(self) -> float:
        """Delay [s] to add to the reply being sent now."""
        with self._lock:
            if not self.delay_s:
                return 0.0
            if self.delay_count is None:
                return self.delay_s
            if self.delay_count > 0:
                self.delay_count -= 1
                return self.delay_s
            return 0.0

    def wait_gate(self, function_code: int, timeout: float = 60.0) -> None:
        """Hold the reply to a request of ``function_code`` until the gate opens."""
        gate = self.gate
        if gate is not None and self.gate_fc in (None, function_code):
            gate.wait(timeout)

    def reconnect(self) -> None:
        with self._lock:
            self.disconnected = False
            self.disconnect_after = None

    def clear(self) -> None:
        """No more faults (stalled motors are freed too)."""
        with self._lock:
            self.drop_replies = self.drop_requests = self.corrupt_crc = 0
            self.drop_fc = None
            self.exception, self.exception_count, self.exception_fc = None, 0, None
            self.delay_s, self.delay_count = 0.0, None
            self.disconnect_after = None
            self.disconnected = False
            self.stall = set()
            self.drop_rate = self.drop_request_rate = 0.0
