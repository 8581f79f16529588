"""One worker thread per bus: applies the console's output to its lamps and polls them.

A fader flood is coalesced here. The worker holds one *slot*, the newest output asked of
its lamps; a new request replaces what is in the slot (newest value wins), so the queue
never grows. While an apply is in flight the next waits in the slot: at most one apply per
bus at a time, and the last value asked is always the last one sent.

Every apply is a `rig apply` (:func:`rig.apply.apply_settings`: limits checked, staged with
read-back, committed, verified by one poll), without waiting for fades and motion. Of the
Modbus lamps only those whose device values changed are sent; the DMX lamps of a universe
are sent together (a universe is one frame). Between applies the worker polls its lamp
nodes (level, motors, moving, faults, watchdog) and reads its sensors, under the bus lock
of :mod:`rig.buslock` like any controller; a DMX dimmer reports what was sent to it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from rig.apply import (
    ApplyResult,
    Options,
    apply_settings,
    commanded_values,
    describe_twin,
    effective_url,
)
from rig.apply_cues import cue_fields
from rig.buslock import bus_locks
from rig.devices import open_bus
from rig.devices.lamps import NodeLamp, Poll
from rig.errors import ConfigError, DeviceError
from rig.patch import LampPatch, RigPatch
from rig.sensors import Sensor, SensorBuses
from twin.scene import LampSetting, Scene

#: [s] between polls when nothing moves, and while something moves
POLL_IDLE_S = 0.5
POLL_BUSY_S = 0.1
#: [s] between sensor readings (a reading may cost the simulated world a prediction)
SENSOR_S = 1.0
#: [s] before a failed apply is tried again (when no newer value came meanwhile)
RETRY_S = 1.0

Report = Callable[[str, dict[str, Any]], None]


class BusWorker(threading.Thread):
    """The worker of one bus ``url``: its patched ``lamps`` and ``sensors``.

    ``report(lamp, fields)`` is called with what a lamp's device reports ("reported",
    "online") and ``measured(target, lux)`` with each sensor reading; ``log(kind, text)``
    records what was sent and every fault."""

    def __init__(self, url: str, patch: RigPatch, scene: Scene, lamps: list[str],
                 sensors: tuple[Sensor, ...], backends: tuple[str, ...], *,
                 report: Report, measured: Callable[[str, float | None], None],
                 log: Callable[[str, str], None]) -> None:
        super().__init__(name=f"rig-serve bus {url}", daemon=True)
        self.url, self.scene, self.backends = url, scene, backends
        self.patch = replace(patch, fade_ms=0)  # the console fades cues itself
        self.lamps = {n: patch.lamps[n] for n in lamps}
        self.sensors = sensors
        self.report, self.measured, self.log = report, measured, log
        self.cond = threading.Condition()
        self.slot: dict[str, LampSetting] | None = None
        self.blackout = False  # the console's blackout: DMX intensities 0, parked ones too
        self.retry_at = 0.0
        self.in_flight = False
        self.stopping = False
        self.committed: dict[str, dict[str, int]] = {}  # device values each lamp took
        self.applies = 0  # applies sent (for tests and the benchmark)
        self.asked = 0  # requests put into the slot
        self._faults: dict[str, tuple[str, ...]] = {}
        self._offline: dict[str, str] = {}
        self._moving = False
        self._sensor_problems: set[str] = set()
        self._sensed = 0.0

    # -- the slot -----------------------------------------------------------------------
    def submit(self, settings: dict[str, LampSetting], blackout: bool = False) -> None:
        """Ask for ``settings`` (every lamp of this bus): replaces what waits in the slot;
        ``blackout``: DMX intensity slots go to 0 even where the patch parks them."""
        mine = {n: s for n, s in settings.items() if n in self.lamps}
        with self.cond:
            self.slot = mine
            self.blackout = blackout
            self.asked += 1
            self.retry_at = 0.0
            self.cond.notify()

    def idle(self) -> bool:
        """Nothing waiting and nothing in flight."""
        with self.cond:
            return self.slot is None and not self.in_flight

    def stop(self) -> bool:
        """Stop after the apply in flight (if any) has ended; what waits is dropped.
        True if a change waiting in the slot (not yet sent) was dropped."""
        with self.cond:
            self.stopping = True
            self.cond.notify()
            return self.slot is not None and bool(self._changed(self.slot))

    def run(self) -> None:
        next_poll = 0.0
        while True:
            with self.cond:
                while not self.stopping:
                    now = time.monotonic()
                    if self.slot is not None and now >= self.retry_at:
                        break
                    if now >= next_poll:
                        break
                    wake = next_poll if self.slot is None else min(next_poll, self.retry_at)
                    self.cond.wait(max(wake - now, 0.001))
                if self.stopping:
                    return
                job = self.slot if time.monotonic() >= self.retry_at else None
                if job is not None:
                    self.slot = None
                self.in_flight = job is not None
            try:
                if job is not None:
                    self._apply(job)
                else:
                    self.poll()
            except Exception as exc:  # noqa: BLE001 - a worker must outlive any one failure
                self.log("error", f"{self.url}: {type(exc).__name__}: {exc}")
            finally:
                with self.cond:
                    self.in_flight = False
            next_poll = time.monotonic() + (POLL_BUSY_S if self._moving or job else
                                            POLL_IDLE_S)

    # -- apply --------------------------------------------------------------------------
    def _changed(self, job: dict[str, LampSetting]) -> dict[str, LampSetting]:
        """The lamps of ``job`` to send: Modbus lamps whose device values differ from what
        they took, and every DMX lamp of the bus when any of them differs."""
        after = self.scene.with_settings(job)
        opt = Options(blackout=self.blackout)
        diff = {n for n in job if commanded_values(self.lamps[n], after.lamp(n), opt,
                                                   cue_fields(job[n])) != self.committed.get(n)}
        if any(self.lamps[n].kind == "dmx" for n in diff):
            diff |= {n for n in job if self.lamps[n].kind == "dmx"}
        return {n: job[n] for n in job if n in diff}

    def _apply(self, job: dict[str, LampSetting]) -> None:
        send = self._changed(job)
        if not send:
            return
        t0 = time.monotonic()
        try:
            res = apply_settings(self.patch, self.scene, send,
                                 Options(backends=self.backends, wait=False,
                                         blackout=self.blackout))
        except ConfigError as exc:  # e.g. outside a node's own travel limits: not retried
            self.log("error", f"{self.url}: not sent: {exc}")
            return
        except DeviceError as exc:  # the bus is busy or gone: tried again
            self._retry(job, f"{self.url}: {exc}")
            return
        self.applies += 1
        ms = 1000.0 * (time.monotonic() - t0)
        self._take(res)
        sent = "; ".join(f"{n} {describe_twin(o.commanded_twin)}" for n, o in res.lamps.items())
        self.log("sent", f"{self.url}: {sent}: {res.message} ({ms:.0f} ms)")
        if not res.success:
            self.log("fault", f"{self.url}: {res.message}")
            failed = {n for n, o in res.lamps.items() if not o.state.startswith("new cue")}
            if failed:
                self._retry(job, None)

    def _retry(self, job: dict[str, LampSetting], why: str | None) -> None:
        if why is not None and why != self._offline.get("", None):
            self.log("fault", why + f"; trying again in {RETRY_S:g} s")
        self._offline[""] = why or ""
        with self.cond:
            if self.slot is None:
                self.slot = job
                self.retry_at = time.monotonic() + RETRY_S

    def _take(self, res: ApplyResult) -> None:
        """Record what each lamp of an apply took and reports."""
        self._offline.pop("", None)
        for name, o in res.lamps.items():
            if o.state.startswith("new cue"):
                self.committed[name] = dict(o.commanded)
            if o.reported_twin is not None:
                moving = False if o.kind == "dmx" else None
                self._note_faults(name, o.faults)  # logged first: the state never leads the log
                self.report(name, {"reported": {**o.reported_twin, "moving": moving,
                                                "faults": list(o.faults), "status": []},
                                   "online": True})
            elif o.error:
                self._went_offline(name, o.error)

    # -- polls --------------------------------------------------------------------------
    def poll(self) -> dict[str, Poll]:
        """Read every lamp node and sensor of the bus once; report what they say."""
        nodes = {n: lp for n, lp in self.lamps.items() if lp.kind == "modbus"}
        got: dict[str, Poll] = {}
        if not nodes and not self.sensors:
            return got
        try:
            with bus_locks([self.url], "rig serve (its poll)"):
                got = self._poll_nodes(nodes)
                self._read_sensors()
        except DeviceError as exc:  # e.g. another rig apply holds the bus
            for n in nodes:
                self._went_offline(n, str(exc))
        self._moving = any(p.busy for p in got.values())
        return got

    def _poll_nodes(self, nodes: dict[str, LampPatch]) -> dict[str, Poll]:
        got: dict[str, Poll] = {}
        buses: dict[str, Any] = {}
        try:
            for name, lp in nodes.items():
                line = lp.bus if self.url.startswith("sim") else self.url
                try:
                    if line not in buses:
                        kw = {"line": lp.bus} if self.url.startswith("sim") else {}
                        buses[line] = open_bus(effective_url(lp, self.backends), "modbus",
                                               **kw)
                    p = _poll_twice(NodeLamp(lp, buses[line]))
                except DeviceError as exc:
                    self._went_offline(name, f"does not answer: {exc}")
                    continue
                got[name] = p
                self._polled(name, lp, p)
        finally:
            for b in buses.values():
                b.close()
        return got

    def _polled(self, name: str, lp: LampPatch, p: Poll) -> None:
        if name in self._offline:
            self.log("info", f"lamp '{name}' answers again ({self.url})")
            del self._offline[name]
        rep = {**lp.twin_values(p.values), "moving": p.busy, "faults": list(p.faults),
               "status": list(p.status), "targets": lp.twin_values(p.targets)}
        self._note_faults(name, p.faults)  # logged first: the state never leads the log
        if "watchdog_tripped" in p.status and "watchdog" not in self._faults.get(name, ()):
            self.log("fault", f"lamp '{name}': watchdog tripped ({self.url})")
        self.report(name, {"reported": rep, "online": True})

    def _read_sensors(self) -> None:
        if not self.sensors or time.monotonic() - self._sensed < SENSOR_S:
            return
        self._sensed = time.monotonic()
        with SensorBuses(self.sensors, self.backends) as sb:
            for s in self.sensors:
                r = sb.read(s, self.patch.retries)
                if s.target:
                    self.measured(s.target, r.lux if r.ok else None)
                if not r.ok and s.name not in self._sensor_problems:
                    self.log("fault", f"sensor '{s.name}' {r.problem}")
                    self._sensor_problems.add(s.name)
                elif r.ok:
                    self._sensor_problems.discard(s.name)

    def _note_faults(self, name: str, faults: tuple[str, ...]) -> None:
        old = self._faults.get(name, ())
        new = tuple(f for f in faults if f not in old)
        if new:
            self.log("fault", f"lamp '{name}' reports {', '.join(new)} ({self.url})")
        self._faults[name] = tuple(faults)

    def _went_offline(self, name: str, why: str) -> None:
        if self._offline.get(name) != why:
            self.log("fault", f"lamp '{name}' offline: {why}")
            self._offline[name] = why
        self.report(name, {"online": False})


def _poll_twice(dev: NodeLamp) -> Poll:
    """One poll, tried once more after a failure (a lost frame is not an offline lamp)."""
    try:
        return dev.poll()
    except DeviceError:
        dev.bus.recover_quietly()
        return dev.poll()


def group_by_bus(patch: RigPatch, sensors: tuple[Sensor, ...], backends: tuple[str, ...]
                 ) -> dict[str, tuple[list[str], tuple[Sensor, ...]]]:
    """Effective bus URL → (its lamps, its sensors)."""
    from rig.sensors import sensor_url

    out: dict[str, tuple[list[str], list[Sensor]]] = {}
    for name, lp in patch.lamps.items():
        out.setdefault(effective_url(lp, backends), ([], []))[0].append(name)
    for s in sensors:
        out.setdefault(sensor_url(s, backends), ([], []))[1].append(s)
    return {u: (lamps, tuple(ss)) for u, (lamps, ss) in out.items()}
