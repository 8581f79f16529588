"""Apply a cue to the rig: check → stage → verify → commit → await → report.

1. Check (no I/O): every lamp of the cue is patched, every value is inside its device's
   range, parameters no device drives stay as configured. A failure raises
   :class:`rig.errors.LimitError`/:class:`ConfigError` and nothing is sent.
2. Identify every node (register-map version, travel limits, commit sequence). Still nothing
   written; a setting outside a node's travel limits is refused here.
3. Stage every lamp: one write-multiple of its contiguous setpoint block, read back and
   compared. Staged values do not act, so a failure here leaves the whole rig unchanged: the
   cue is abandoned and nothing is committed.
4. Commit every lamp (one register write each; Ctrl-C and SIGTERM are held until all are
   sent) and send the DMX universes, so the picture changes at once. A node acts on a
   commit all or nothing: a lamp has the whole old cue or the whole new one, never half.
   A lamp whose commit failed is then labelled from its commit sequence read back (new,
   old), else from how its commit requests ended (acknowledged: new; every one refused
   with an exception: old); "unknown" only when neither tells.
5. Await motion and fades (bounded by ``timeout_s``; progress on a terminal), then read the
   final state of every lamp.

Every request is an absolute write or a read, hence idempotent: timeouts, bad CRCs and
exceptions 04/06 are retried ``retries`` times with doubling backoff, each failed try
followed by :meth:`RegisterBus.recover` (drop stale input). Exceptions 01/02/03 are final.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from rig.apply_cues import cue_fields
from rig.apply_dmx import (
    blackout_values,
    dmx_note,
    lamp_slots,
    motion_estimate,
    recall,
    remember,
    waited_text,
)
from rig.backends import bus_url
from rig.buslock import bus_locks
from rig.bussession import is_shared, shared_bus
from rig.devices import open_bus, parse_url
from rig.devices.base import Bus, WireStats
from rig.devices.lamps import STAGE_NAMES, DmxLamp, NodeLamp, Poll
from rig.errors import ConfigError, DeviceError, DeviceRefused, LimitError
from rig.interrupts import Interrupted, held, interrupt_on_term
from rig.journal import journal_path, read_journal, write_journal
from rig.outcome import (
    NEW,
    NEW_COMMITTED,
    UNCHANGED,
    UNKNOWN,
    LampOutcome,
    cue_summary,
    fill_report,
    judge_poll,
    label_commit,
    report_after_interrupt,
)
from rig.patch import MOTORS, LampPatch, RigPatch
from rig.regmap import load_regmap
from twin.scene import Lamp, LampSetting, Scene
from twin.wording import count

T = TypeVar("T")
RETRYABLE_CODES = (4, 5, 6)  # device failure, acknowledge (busy working), busy


@dataclass
class ApplyResult:
    """Like scipy's OptimizeResult: ``success``, ``message``, and the details."""

    success: bool
    message: str
    lamps: dict[str, LampOutcome]
    committed: bool = False
    retries: int = 0
    elapsed_s: float = 0.0
    wire_s: float = 0.0  # [s] from the first request to the last (buses already open)
    stats: dict[str, WireStats] = field(default_factory=dict)
    requests: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what the report can and cannot vouch for

    @property
    def failed(self) -> list[str]:
        return [n for n, o in self.lamps.items() if o.error]


@dataclass(frozen=True)
class Options:
    """``backends``: URL overrides (see :func:`effective_url`); ``dry_run``; ``wait`` for
    motion; ``progress`` stream or None; ``per_register``: one FC06 per register instead of
    one write-multiple (the benchmark's baseline)."""

    backends: tuple[str, ...] = ()
    dry_run: bool = False
    wait: bool = True
    progress: Any = None
    per_register: bool = False
    poll_s: float = 0.02
    blackout: bool = False  # DMX intensity slots at 0, parked ones too (a blackout)
    keep_motors: bool = False  # apply_blackout: Modbus motors stay where the nodes have them


# -- 1. check -------------------------------------------------------------------------------
def lamp_targets(patch: RigPatch, scene: Scene, settings: dict[str, LampSetting]
                 ) -> dict[str, tuple[LampPatch, Lamp]]:
    """The patched lamps of the cue with their new twin state; refuses what devices cannot do."""
    after = scene.with_settings(settings)
    out: dict[str, tuple[LampPatch, Lamp]] = {}
    for name, st in settings.items():
        before, lamp = scene.lamp(name), after.lamp(name)
        lp = patch.lamps.get(name)
        driven = set() if lp is None else {"level"} | (
            {"cone"} if lp.cone is not None or lp.zoom_deg is not None else set()) | (
            {"doors"} if lp.doors is not None else set()) | (
            lp.fixture.drives & {"aim"} if lp.fixture is not None else set())
        for key in ("level", "cone", "flaps", "doors", "aim"):
            if getattr(st, key) is not None and key not in driven \
                    and getattr(lamp, key) != getattr(before, key):
                what = "is not patched to any device" if lp is None else \
                    f"has no device for {key} (patched: {', '.join(sorted(driven))})"
                raise LimitError(f"{what}; {key} can only stay as configured",
                                 file=patch.file, where=f"lamp '{name}'", key=key)
        if lp is not None:
            out[name] = (lp, lamp)
    return out


def effective_url(lp: LampPatch, backends: tuple[str, ...]) -> str:
    """The bus a lamp uses: its patch URL, unless a ``--backend`` overrides it: ``BUS=URL``
    naming its bus, else a URL of a scheme that can carry its kind (``sim`` overrides
    everything; the last match wins): :func:`rig.backends.bus_url`."""
    return bus_url(lp.bus, lp.kind, backends)


# -- retry ----------------------------------------------------------------------------------
class _Retrier:
    def __init__(self, patch: RigPatch) -> None:
        self.retries, self.backoff = patch.retries, patch.backoff_s
        self.count = 0

    def __call__(self, bus: Bus, fn: Callable[[], T]) -> T:
        for attempt in range(self.retries + 1):
            try:
                return fn()
            except DeviceRefused as exc:
                if exc.code not in RETRYABLE_CODES or attempt == self.retries:
                    raise
            except DeviceError:
                if attempt == self.retries:
                    raise
            self.count += 1
            time.sleep(self.backoff * 2 ** attempt)
            bus.recover_quietly()
        raise AssertionError("unreachable")


# -- the sequence ---------------------------------------------------------------------------
def apply_settings(patch: RigPatch, scene: Scene, settings: dict[str, LampSetting],
                   options: Options | None = None) -> ApplyResult:
    """Apply ``settings`` (lamp → LampSetting, twin units) to the patched rig of ``scene``.

    Raises LimitError/ConfigError before anything is sent, BusBusy when another controller
    holds a bus; otherwise returns an :class:`ApplyResult` (``success`` False names the
    lamps that failed and what they failed to do, and says what state the rig is in).
    Ctrl-C or SIGTERM raise :class:`rig.interrupts.Interrupted` whose ``result`` says what
    each lamp holds; during the commit phase they are held until every commit is sent.
    """
    opt = options or Options()
    targets = lamp_targets(patch, scene, settings)
    outcomes = {name: _outcome(name, lp, commanded_values(lp, lamp, opt,
                                                          cue_fields(settings.get(name))), opt)
                for name, (lp, lamp) in targets.items()}
    if opt.dry_run:
        result = ApplyResult(success=True, message="dry run: nothing sent", lamps=outcomes)
        result.requests = dry_run_requests(patch, targets, outcomes, opt)
        return result
    return _execute(patch, scene, outcomes, opt, recovering=False)


def commanded_values(lp: LampPatch, lamp: Lamp, opt: Options,
                     sets: frozenset[str] = frozenset()) -> dict[str, int]:
    """A lamp's device values for its twin state (``sets``: the fields its cue sets, for
    the park's merge); in a blackout (``opt.blackout``) a DMX lamp's intensity slots at 0,
    parked ones too (the blackout wins over a park), every other slot as it is."""
    cmd = lp.device_values(lamp, sets)
    return blackout_values(lp, cmd) if opt.blackout and lp.kind == "dmx" else cmd


def recover_cue(patch: RigPatch, scene: Scene, options: Options | None = None
                ) -> ApplyResult:
    """Roll the rig forward to the cue its journal holds (:mod:`rig.journal`): every lamp
    an unfinished apply left on the old cue or in an unknown state is staged and committed
    again; a lamp whose committed targets already are the cue's is only verified."""
    opt = options or Options()
    path = journal_path(_rig_urls(patch, opt))
    try:
        lamps = read_journal(path) if path is not None else {}
    except ValueError as exc:
        raise ConfigError(str(exc), file=str(path)) from None
    if not lamps:
        return ApplyResult(success=True, lamps={}, message="nothing to recover: every lamp "
                           "of the last apply on this rig reported its cue")
    outcomes: dict[str, LampOutcome] = {}
    for name, rec in lamps.items():
        lp = patch.lamps.get(name)
        o = _outcome(name, lp, dict(rec.get("commanded", {})), opt) if lp else None
        if o is None or o.address != rec.get("address"):
            raise ConfigError(f"is patched differently now ({o.address if o else 'not at all'}"
                              f", journal: {rec.get('address')}); apply a cue instead",
                              file=str(path), where=f"lamp '{name}'")
        outcomes[name] = o
    return _execute(patch, scene, outcomes, opt, recovering=True)


def apply_blackout(patch: RigPatch, scene: Scene, options: Options | None = None
                   ) -> ApplyResult:
    """Blackout: every patched lamp's intensity to 0 and nothing else changed. A DMX lamp's
    other slots stay as last sent (:func:`rig.apply_dmx.recall`; the simulated universe's
    frame under ``sim``; else the configured state under its park), a parked intensity
    at 0 too, a holding park (``park_mode = "hold"``) over the other slots; a Modbus lamp's
    motors stay at the targets its node reports at identify."""
    opt = dataclasses.replace(options or Options(), blackout=True, keep_motors=True)
    outcomes: dict[str, LampOutcome] = {}
    for name, lp in patch.lamps.items():
        cmd = lp.device_values(scene.lamp(name))
        if lp.kind == "dmx":
            frame = _last_frame(lp, effective_url(lp, opt.backends))
            cmd = blackout_values(lp, lamp_slots(lp, frame) if frame else cmd)
        else:
            cmd["level"] = 0  # the motors: the node's own targets, read at identify
        outcomes[name] = _outcome(name, lp, cmd, opt)
    if opt.dry_run:
        result = ApplyResult(success=True, message="dry run: nothing sent", lamps=outcomes)
        targets = {n: (lp, scene.lamp(n)) for n, lp in patch.lamps.items()}
        result.requests = dry_run_requests(patch, targets, outcomes, opt)
        if any(lp.kind == "modbus" for lp in patch.lamps.values()):
            result.requests.append("blackout: each Modbus lamp's motor setpoints are the "
                                   "targets its node reports at identify (shown: the "
                                   "configured ones)")
        return result
    return _execute(patch, scene, outcomes, opt, recovering=False)


def _last_frame(lp: LampPatch, url: str) -> bytes | None:
    """The frame last sent on a DMX lamp's bus ``url``: the simulated universe's under the
    in-process sim, else what an apply on this host remembers; None when neither knows."""
    if url.startswith("sim"):
        from rig.devices.sim import SIM_UNIVERSES

        u = SIM_UNIVERSES.get(lp.bus)
        return bytes(u.channels) if u is not None and u.frames else None
    return recall(url)


def _rig_urls(patch: RigPatch, opt: Options) -> list[str]:
    """The effective bus of every patched lamp: what names the rig's journal."""
    return [effective_url(lp, opt.backends) for lp in patch.lamps.values()]


def _execute(patch: RigPatch, scene: Scene, outcomes: dict[str, LampOutcome], opt: Options,
             recovering: bool) -> ApplyResult:
    """Lock the buses, open them, run the sequence, close them."""
    t0 = time.monotonic()
    result = ApplyResult(success=False, message="", lamps=outcomes)
    buses: dict[tuple[str, str], Bus] = {}
    retry = _Retrier(patch)
    urls = [effective_url(patch.lamps[n], opt.backends) for n in outcomes]
    estimates: dict[str, dict[str, tuple[float, bool]]] = {}
    try:
        with interrupt_on_term(), bus_locks(urls):
            devices = _open_devices(patch, scene, list(outcomes), opt, buses)
            seq = _Sequence(patch, devices, outcomes, result, retry, opt, buses)
            seq.estimates = estimates
            seq.journal, seq.recovering = journal_path(_rig_urls(patch, opt)), recovering
            seq.run()
    except Interrupted as exc:
        exc.args = (result.message or "interrupted",)
        exc.result = result
        raise
    finally:
        for bus in buses.values():
            if is_shared(bus):  # a session's handle (rig.bussession): it closes it
                continue
            try:
                bus.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
        result.retries = retry.count
        result.elapsed_s = time.monotonic() - t0
        result.stats = {f"{u} ({k})": b.stats for (u, k), b in buses.items()}
        result.notes = [dmx_note(label, b.url, b.stats.requests,
                                 waited_text(estimates.get(label, {})))
                        for (label, k), b in buses.items() if k == "dmx"]
    return result


def _outcome(name: str, lp: LampPatch, cmd: dict[str, int], opt: Options) -> LampOutcome:
    addr = f"{effective_url(lp, opt.backends)} " + (
        f"unit {lp.unit}" if lp.kind == "modbus" else f"dmx {lp.dmx}")
    return LampOutcome(name=name, kind=lp.kind, address=addr, commanded=cmd,
                       commanded_twin=lp.twin_values(cmd))


def _open_devices(patch: RigPatch, scene: Scene, names: list[str], opt: Options,
                  buses: dict[tuple[str, str], Bus]) -> dict[str, NodeLamp | DmxLamp]:
    """Open each bus of the cue once (into ``buses``) and put the cue's lamps on them."""
    devices: dict[str, NodeLamp | DmxLamp] = {}
    for name in names:
        lp = patch.lamps[name]
        url = effective_url(lp, opt.backends)
        key = _bus_key(lp, opt)
        if key not in buses:
            kw = {"line": lp.bus} if url.startswith("sim") else {}
            buses[key] = shared_bus(url, lp.kind, **kw) or open_bus(url, lp.kind, **kw)
            if lp.kind == "dmx":
                _seed_universe(patch, scene, opt, key, buses[key])
        bus = buses[key]
        devices[name] = NodeLamp(lp, bus) if lp.kind == "modbus" else DmxLamp(lp, bus)
    return devices


def _bus_key(lp: LampPatch, opt: Options) -> tuple[str, str]:
    """Which open bus a lamp uses: its effective URL and kind; the in-process sim keeps one
    simulated universe per DMX line of the patch (sACN and Art-Net universes stay apart)."""
    url = effective_url(lp, opt.backends)
    if lp.kind == "dmx" and url.startswith("sim") and url != lp.bus:
        return (f"{url} [{lp.bus}]", lp.kind)
    return (url, lp.kind)


def _seed_universe(patch: RigPatch, scene: Scene, opt: Options, key: tuple[str, str],
                   bus: Bus) -> None:
    """DMX has no read-back and a fresh universe is all zeros: every lamp patched on this
    universe starts from what was last sent to it (:func:`_last_frame`: this host's memory
    of the bus, the simulated universe's own), so a lamp outside the cue keeps the earlier
    cue's state as a Modbus node does; from its configured state where nothing is known."""
    for name, lp in patch.lamps.items():
        if lp.kind == "dmx" and _bus_key(lp, opt) == key:
            frame = _last_frame(lp, effective_url(lp, opt.backends))
            data = frame[lp.first_channel - 1:lp.first_channel - 1 + lp.footprint] if frame \
                else DmxLamp.channel_bytes(_FakeDmx(lp), lp.device_values(scene.lamp(name)))
            bus.stage(lp.first_channel, data)
            bus.commit(lp.first_channel, len(data))


@dataclass
class _Sequence:
    """One apply after the check: identify → stage → commit → settle → await → conclude.

    ``tries`` records, per lamp, how each commit request ended ("acked", "refused" or
    "lost"): with the commit sequence read back afterwards it tells each lamp's state."""

    patch: RigPatch
    devices: dict[str, NodeLamp | DmxLamp]
    outcomes: dict[str, LampOutcome]
    result: ApplyResult
    retry: _Retrier
    opt: Options
    buses: dict[tuple[str, str], Bus]
    phase: str = "identify"
    tries: dict[str, list[str]] = field(default_factory=dict)
    old_seq: dict[str, int] = field(default_factory=dict)
    journal: Path | None = None  # the rig's journal (rig.journal); None: keep none
    estimates: dict[str, dict[str, tuple[float, bool]]] = field(default_factory=dict)
    recovering: bool = False  # rig apply --recover: lamps already on the cue are left alone
    already: list[str] = field(default_factory=list)

    def run(self) -> None:
        tw = time.monotonic()
        try:
            if not self.identify() or not self.stage():
                return
            self.phase = "commit"
            self.record()
            with held() as hits:  # Ctrl-C / SIGTERM wait until every commit is sent
                self.commit()
            self.settle()
            if hits:
                raise Interrupted("", hits[0])
            self.phase = "await"
            _await(self.patch, self.devices, self.outcomes, self.retry, self.opt)
            self.result.wire_s = time.monotonic() - tw
        except Interrupted as exc:
            self.interrupted(exc)
            self.confirm()
            raise
        self.conclude()
        self.confirm()

    # -- stages -------------------------------------------------------------------------
    def identify(self) -> bool:
        """Read every node's identity, travel limits and commit sequence; clear faults."""
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            try:
                self.retry(dev.bus, dev.identify)
                if dev.faults:
                    self.retry(dev.bus, dev.clear_faults)
            except DeviceError as exc:
                o.error = f"failed to identify: {exc}"
                return self.abandon(name)
            if isinstance(dev, NodeLamp):
                if self.opt.keep_motors:  # level 0, the motors where the node has them
                    o.commanded = {**dev.active, "level": 0}
                    o.commanded_twin = dev.patch.twin_values(o.commanded)
                _check_travel(dev, o)
            o.phase = "identified"
            if self.recovering and isinstance(dev, NodeLamp) and all(
                    dev.active.get(k) == v for k, v in o.commanded.items()):
                o.phase, o.state = "committed", NEW_COMMITTED  # only verified, not resent
                self.already.append(name)
        return True

    def stage(self) -> bool:
        """Write (and read back) every lamp's setpoints; nothing acts yet."""
        self.phase = "stage"
        p = self.patch
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            if o.phase == "committed":
                continue
            try:
                if isinstance(dev, NodeLamp):
                    words = dev.stage_words(o.commanded, p.fade_ms, p.motor_speed,
                                            p.motor_accel)
                    if self.opt.per_register:
                        _stage_per_register(dev, words, self.retry)
                    else:
                        self.retry(dev.bus, lambda d=dev, w=words: d.stage(w))
                else:
                    data = dev.channel_bytes(o.commanded)
                    self.retry(dev.bus, lambda d=dev, b=data: d.stage(b))
            except DeviceError as exc:
                o.error = f"failed to stage its setpoints: {exc}"
                return self.abandon(name)
            o.phase = "staged"
        return True

    def commit(self) -> None:
        """Commit every lamp (sequence + 1) and send the DMX universes."""
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            if o.phase == "committed":
                continue
            self.old_seq[name] = dev.commit_seq
            seq = dev.commit_seq % 65535 + 1
            tries = self.tries.setdefault(name, [])
            try:
                self.retry(dev.bus, lambda d=dev, s=seq, t=tries: _commit_once(d, s, t))
                o.phase, o.state = "committed", NEW_COMMITTED
            except DeviceError as exc:
                o.error = f"failed to commit: {exc}"
                o.state = UNKNOWN
            dev.commit_seq = seq
            self.result.committed = True
        for bus in self.buses.values():
            try:
                self.retry(bus, bus.flush)
            except DeviceError as exc:
                for name, dev in self.devices.items():
                    if dev.bus is bus:
                        self.outcomes[name].error = f"failed to send the DMX frame: {exc}"
                        self.outcomes[name].state = "unknown"
        self.after_dmx_sent()

    def after_dmx_sent(self) -> None:
        """DMX has no read-back: each moving fixture without a simulated receiver is busy
        for its motors' estimated travel from the frame sent last (rig.apply_dmx), and
        this frame becomes the one sent last."""
        labels = {id(b): label for (label, _), b in self.buses.items()}
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            if not isinstance(dev, DmxLamp) or dev.sim is not None or o.phase != "committed":
                continue
            before = recall(dev.bus.url.text)
            t = motion_estimate(dev.patch, before, o.commanded)
            if t > 0:
                self.estimates.setdefault(labels[id(dev.bus)], {})[name] = (t, before is not None)
                if self.opt.wait:
                    dev.moving_until = time.monotonic() + t
        for (_, kind), bus in self.buses.items():
            if kind == "dmx" and bus.url.scheme != "sim":
                remember(bus.url.text, bytes(bus.live))

    def settle(self) -> None:
        """Label each lamp whose commit failed by reading its commit sequence back."""
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            if isinstance(dev, NodeLamp) and o.phase == "staged":
                label_commit(o, dev, self.old_seq[name], self.tries.get(name, []),
                              self._read_back(dev))

    def _read_back(self, dev: NodeLamp) -> Poll | None:
        try:
            return self.retry(dev.bus, dev.poll)
        except DeviceError:
            return None

    def interrupted(self, exc: Interrupted) -> None:
        """Say what the rig holds after Ctrl-C / SIGTERM; read back lamps not yet reported."""
        what = "Ctrl-C" if exc.signum == signal.SIGINT else signal.Signals(exc.signum).name
        if self.phase in ("identify", "stage"):
            for o in self.outcomes.values():
                o.state = UNCHANGED
            self.result.message = f"interrupted ({what}) before commit: nothing changed on " \
                                  "the rig"
            return
        for name, dev in self.devices.items():
            o = self.outcomes[name]
            if o.reported is None and isinstance(dev, NodeLamp):
                report_after_interrupt(o, dev, self._read_back(dev))
            elif o.reported is None:  # DMX: the values being sent
                fill_report(o, dev, dev.poll())
        if self.phase == "await":
            self.result.message = (f"interrupted ({what}) while lamps were moving: every "
                                   "lamp has its whole new cue committed and goes on to it")
        else:
            self.result.message = (f"interrupted ({what}) during commit: every commit was "
                                   "sent first; " + cue_summary(self.outcomes))

    def abandon(self, name: str) -> bool:
        for o in self.outcomes.values():
            o.state = UNCHANGED
        self.result.success = False
        self.result.message = (f"lamp '{name}' {self.outcomes[name].error}; cue abandoned "
                               "before commit: no lamp was changed")
        return False

    def conclude(self) -> None:
        failed = [n for n, o in self.outcomes.items() if o.error]
        self.result.success = not failed
        if failed:
            self.result.message = "; ".join(f"lamp '{n}' {self.outcomes[n].error}"
                                            for n in failed)
            if any(o.state != NEW for o in self.outcomes.values()):
                self.result.message += "; " + cue_summary(self.outcomes)
        elif self.recovering:
            rolled = [n for n in self.outcomes if n not in self.already]
            self.result.message = "recovered: " + "; ".join(
                f"{what}: {', '.join(names)}" for what, names in (
                    ("rolled forward", rolled), ("already on the cue", self.already)) if names)
        else:
            self.result.message = f"applied to {count(len(self.outcomes), 'lamp')}"

    # -- the journal (rig.journal) ------------------------------------------------------
    def _journaled(self) -> dict[str, dict[str, Any]]:
        try:
            return read_journal(self.journal) if self.journal is not None else {}
        except ValueError:
            return {}  # unreadable: this cue's record replaces it

    def record(self) -> None:
        """Before the commit phase: this cue's lamps join the rig's journal."""
        lamps = self._journaled()
        for name, o in self.outcomes.items():
            lamps[name] = {"address": o.address, "commanded": o.commanded}
        self._write(lamps)

    def confirm(self) -> None:
        """After it: lamps that report the new cue leave the journal; say what is left."""
        if not self.result.committed and not self.recovering:
            return
        lamps = self._journaled()
        for name, o in self.outcomes.items():
            if o.state.startswith("new cue"):
                lamps.pop(name, None)
        self._write(lamps)
        if lamps and self.journal is not None:
            self.result.message += (f"; `rig apply --recover` (same --config and --backend) "
                                    f"rolls {', '.join(lamps)} forward to the cue")

    def _write(self, lamps: dict[str, dict[str, Any]]) -> None:
        if self.journal is None:
            return
        try:
            write_journal(self.journal, lamps, self.patch.file)
        except OSError as exc:
            self.result.message += f" (the journal {self.journal} could not be written: " \
                                   f"{exc.strerror or exc}; no recovery record)"
            self.journal = None


def _check_travel(dev: NodeLamp, o: LampOutcome) -> None:
    """A setpoint outside the node's own travel limits is refused before any write."""
    for m in MOTORS:
        lo, hi = dev.travel[m]
        v = o.commanded[m]
        if not lo <= v <= hi:
            raise LimitError(f"{m} needs {v} steps, outside the node's travel limits "
                             f"{lo}..{hi}; nothing was written", where=f"lamp '{o.name}'",
                             key=m)


def _commit_once(dev: NodeLamp | DmxLamp, seq: int, tries: list[str]) -> None:
    """One commit request, its fate recorded: acknowledged, refused (a Modbus exception:
    the node did not act, all or nothing) or lost (no reply: it may or may not have)."""
    try:
        dev.commit(seq)
    except DeviceRefused as exc:
        tries.append(f"refused (exception {exc.code})")
        raise
    except DeviceError:
        tries.append("lost")
        raise
    tries.append("acked")


def _stage_per_register(dev: NodeLamp, words: list[int], retry: _Retrier) -> None:
    """Baseline: one FC06 per register, each read back by its own FC03."""
    for k, w in enumerate(words):
        a = dev.stage_at + k
        retry(dev.bus, lambda a=a, w=w: dev.bus.write_register(dev.unit, a, w))
        back = retry(dev.bus, lambda a=a: dev.bus.read_holding(dev.unit, a, 1))
        if back != [w]:
            raise DeviceError(f"register {a} read back {back}, wrote {w}", device=dev.name)


def _await(patch: RigPatch, devices: dict[str, NodeLamp | DmxLamp],
           outcomes: dict[str, LampOutcome], retry: _Retrier, opt: Options) -> None:
    """Poll the committed lamps until motion and fades end (or ``timeout_s``), then fill
    in what every lamp reports."""
    pending = {n: d for n, d in devices.items() if outcomes[n].phase == "committed"}
    deadline = time.monotonic() + patch.timeout_s
    start: dict[str, Poll] = {}
    last: dict[str, Poll] = {}
    try:
        while pending:
            for name, dev in list(pending.items()):
                try:
                    p = retry(dev.bus, dev.poll)
                except DeviceError as exc:
                    outcomes[name].error = f"failed to report its state after commit: {exc}"
                    outcomes[name].state = NEW_COMMITTED + "; its state could not be read back"
                    del pending[name]
                    continue
                start.setdefault(name, p)
                last[name] = p
                if judge_poll(outcomes[name], dev, p) or not opt.wait or not p.busy:
                    del pending[name]
            if pending and time.monotonic() > deadline:
                for name in pending:  # a stall already judged stays the first cause
                    late = f"failed to finish moving/fading within {patch.timeout_s:g} s"
                    o = outcomes[name]
                    o.error = late if o.error is None else f"{o.error}; {late}"
                    o.state = NEW_COMMITTED + "; still moving"
                break
            if pending:
                _progress(opt, start, last, pending, outcomes)
                time.sleep(opt.poll_s)
    finally:
        if opt.progress is not None and start:
            opt.progress.write("\r\033[K")
            opt.progress.flush()
        _final_report(devices, outcomes, last)


def _final_report(devices: dict[str, NodeLamp | DmxLamp], outcomes: dict[str, LampOutcome],
                  last: dict[str, Poll]) -> None:
    for name, p in last.items():
        o = outcomes[name]
        fill_report(o, devices[name], p)
        if o.error is None:
            o.phase, o.state = "done", NEW
    for name, dev in devices.items():  # DMX lamps report what is being sent
        if isinstance(dev, DmxLamp) and outcomes[name].reported is None:
            fill_report(outcomes[name], dev, dev.poll())


def _progress(opt: Options, start: dict[str, Poll], last: dict[str, Poll],
              pending: dict[str, Any], outcomes: dict[str, LampOutcome]) -> None:
    if opt.progress is None:
        return
    parts = []
    for name in pending:
        s, p = start[name], last[name]
        fr = []
        for k, tgt in p.targets.items():
            d0 = abs(tgt - s.values.get(k, tgt))
            fr.append(1.0 if d0 == 0 else 1.0 - min(1.0, abs(tgt - p.values[k]) / d0))
        parts.append(f"{name} {100 * min(fr):3.0f}%")
    opt.progress.write("\r\033[Kmoving: " + "  ".join(parts))
    opt.progress.flush()


# -- dry run --------------------------------------------------------------------------------
def dry_run_requests(patch: RigPatch, targets: dict[str, tuple[LampPatch, Lamp]],
                     outcomes: dict[str, LampOutcome], opt: Options) -> list[str]:
    """The exact requests a real apply sends (commit sequence numbers shown as N+1: they
    depend on what each node reports when identified)."""
    rm = load_regmap()
    out: list[str] = []
    n_in = rm.n_input
    lo = rm.h("door_x_min_lo")
    n_lim = rm.h("cone_hi") - lo + 1
    stage_at = rm.h(STAGE_NAMES[0])
    status_at = rm.i("status")
    for name, (lp, _) in targets.items():
        url = effective_url(lp, opt.backends)
        o = outcomes[name]
        if lp.kind == "modbus":
            u = lp.unit
            words = [o.commanded["level"], *(o.commanded[m] & 0xFFFF for m in MOTORS),
                     patch.fade_ms, patch.motor_speed, patch.motor_accel]
            out += [f"{url} unit {u} ({name}): FC04 read input {0}..{n_in - 1} (identify)",
                    f"{url} unit {u} ({name}): FC03 read holding {lo}..{lo + n_lim - 1} "
                    "(travel limits)"]
            if opt.per_register:
                for k, w in enumerate(words):
                    out.append(f"{url} unit {u} ({name}): FC06 write holding {stage_at + k} "
                               f"= {w} ({STAGE_NAMES[k]}); FC03 read it back")
            else:
                out += [f"{url} unit {u} ({name}): FC16 write holding {stage_at}.."
                        f"{stage_at + len(words) - 1} = {words} ({', '.join(STAGE_NAMES)})",
                        f"{url} unit {u} ({name}): FC03 read holding {stage_at}.."
                        f"{stage_at + len(words) - 1} (verify)"]
    for name, (lp, _) in targets.items():
        url = effective_url(lp, opt.backends)
        if lp.kind == "modbus":
            out.append(f"{url} unit {lp.unit} ({name}): FC06 write holding "
                       f"{rm.h('commit')} = N+1 (commit; N = commit_seq read at identify)")
    dmx: dict[str, list[str]] = {}
    for name, (lp, _) in targets.items():
        if lp.kind == "dmx":
            vals = DmxLamp.channel_bytes(_FakeDmx(lp), outcomes[name].commanded)
            first = lp.first_channel
            held = lp.fixture.held() if lp.fixture is not None else []
            dmx.setdefault(effective_url(lp, opt.backends), []).append(
                f"ch {first}..{first + len(vals) - 1} = {list(vals)} ({name}"
                + (f"; held at the profile's defaults: {', '.join(held)}" if held else "")
                + ")")
    for url, parts in dmx.items():
        out.append(f"{url}: {_dmx_carrier(url)}, start code 0 + 512 channels: "
                   + "; ".join(parts) + "; other channels unchanged")
    for name, (lp, _) in targets.items():
        if lp.kind == "modbus":
            url = effective_url(lp, opt.backends)
            out.append(f"{url} unit {lp.unit} ({name}): FC04 read input {status_at}.."
                       f"{n_in - 1} (poll until motion and fade end)")
    return out


def _dmx_carrier(url: str) -> str:
    """How a universe goes out on the bus at ``url`` (for the dry run)."""
    scheme = parse_url(url).scheme
    return {"sacn": "sACN E1.31 data packet (sequence, priority, CID per docs/rig.md)",
            "artnet": "Art-Net 4 ArtDmx (sequence; ArtSync when sync=1)",
            "sim": "in-process simulated universe"}.get(scheme, "Enttec label 6 send DMX")


class _FakeDmx:
    def __init__(self, lp: LampPatch) -> None:
        self.patch = lp


def describe_twin(values: dict[str, Any] | None) -> str:
    """Twin-unit values as text: level, cone_deg [°], doors_deg [°]."""
    if not values:
        return "-"
    parts = [f"level {values['level']:.4f}"] if "level" in values else []
    if "cone_deg" in values:
        parts.append(f"cone {values['cone_deg']:.2f}°")
    if "pan_deg" in values and "tilt_deg" in values:
        parts.append(f"pan {values['pan_deg']:.2f}° tilt {values['tilt_deg']:.2f}°")
    if "doors_deg" in values:
        d = values["doors_deg"]
        parts.append("doors " + "/".join(f"{d[k]:.1f}" for k in ("x_min", "x_max", "y_min",
                                                                 "y_max")) + "°")
    return ", ".join(parts)


def reported_settings(result: ApplyResult, scene: Scene) -> dict[str, LampSetting]:
    """The device-reported state as twin settings (for predicting what the rig really does)."""
    return {name: setting_from_twin(scene.lamp(name), o.reported_twin)
            for name, o in result.lamps.items() if o.reported_twin}


def setting_from_twin(lamp: Lamp, tw: dict[str, Any]) -> LampSetting:
    """Twin-unit device values (LampPatch.twin_values: level, cone_deg, doors_deg) of one
    lamp as a LampSetting; a cone or doors the lamp does not have stay absent."""
    from twin.scene import Doors

    cone = math.radians(tw["cone_deg"]) if "cone_deg" in tw and lamp.cone is not None \
        else None
    doors = None
    if "doors_deg" in tw and lamp.doors is not None:
        base = lamp.doors or Doors()
        doors = dataclasses.replace(base, **{k: math.radians(v)
                                             for k, v in tw["doors_deg"].items()})
    aim = tuple(tw["aim"]) if "aim" in tw else None
    return LampSetting(level=min(max(tw.get("level", lamp.level), 0.0), 1.0), cone=cone,
                       doors=doors, aim=aim)


def progress_stream() -> Any:
    """sys.stdout when it is a terminal (for the progress line), else None."""
    return sys.stdout if sys.stdout.isatty() else None
