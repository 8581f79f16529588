"""Apply a cue to the rig: check → stage → verify → commit → await → report.

1. Check (no I/O): every lamp of the cue is patched, every value is inside its device's
   range, parameters no device drives stay as configured. A failure raises
   :class:`rig.errors.LimitError`/:class:`ConfigError` and nothing is sent.
2. Identify every node (register-map version, travel limits, commit sequence). Still nothing
   written; a setting outside a node's travel limits is refused here.
3. Stage every lamp: one write-multiple of its contiguous setpoint block, read back and
   compared. Staged values do not act, so a failure here leaves the whole rig unchanged: the
   cue is abandoned and nothing is committed.
4. Commit every lamp (one register write each; Ctrl-C is deferred until all are done) and
   send the DMX universes, so the picture changes at once. A node acts on a commit all or
   nothing: a lamp has the whole old cue or the whole new one, never half.
5. Await motion and fades (bounded by ``timeout_s``; progress on a terminal), then read the
   final state of every lamp.

Every request is an absolute write or a read, hence idempotent: timeouts, bad CRCs and
exceptions 04/06 are retried ``retries`` times with doubling backoff, each failed try
followed by :meth:`RegisterBus.recover` (drop stale input). Exceptions 01/02/03 are final.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from rig.devices import open_bus, parse_url
from rig.devices.base import Bus, WireStats
from rig.devices.lamps import STAGE_NAMES, DmxLamp, NodeLamp, Poll
from rig.errors import ConfigError, DeviceError, DeviceRefused, LimitError
from rig.patch import MOTORS, LampPatch, RigPatch
from rig.regmap import load_regmap
from twin.scene import Lamp, LampSetting, Scene

T = TypeVar("T")
RETRYABLE_CODES = (4, 5, 6)  # device failure, acknowledge (busy working), busy


@dataclass
class LampOutcome:
    """What happened to one lamp. ``phase``: how far it got ("checked", "identified",
    "staged", "committed", "done"); ``error`` what it failed to do, if anything;
    ``commanded``/``reported`` device units; ``reported_twin`` the report in twin units."""

    name: str
    kind: str
    address: str
    commanded: dict[str, int]
    commanded_twin: dict[str, Any]
    phase: str = "checked"
    error: str | None = None
    reported: dict[str, int] | None = None
    reported_twin: dict[str, Any] | None = None
    faults: tuple[str, ...] = ()
    state: str = "unchanged"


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
            {"doors"} if lp.doors is not None else set())
        for key in ("level", "cone", "flaps", "doors"):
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
    """The bus a lamp uses: its patch URL, unless a ``--backend`` URL of a scheme that can
    carry its kind overrides it (``sim`` overrides everything; the last match wins)."""
    url = lp.bus
    for b in backends:
        try:
            u = parse_url(b)
        except ValueError as exc:
            raise ConfigError(str(exc), where="--backend", key=b) from None
        if lp.kind in u.kinds():
            url = b
    return url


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
            recover = getattr(bus, "recover", None)
            if recover is not None:
                try:
                    recover()
                except DeviceError:
                    pass
        raise AssertionError("unreachable")


@contextmanager
def _deferred_sigint() -> Iterator[list[bool]]:
    """Hold Ctrl-C until the block ends (main thread only), then raise KeyboardInterrupt."""
    hit: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield hit
        return
    old = signal.signal(signal.SIGINT, lambda *_: hit.append(True))
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, old)
    if hit:
        raise KeyboardInterrupt


# -- the sequence ---------------------------------------------------------------------------
def apply_settings(patch: RigPatch, scene: Scene, settings: dict[str, LampSetting],
                   options: Options | None = None) -> ApplyResult:
    """Apply ``settings`` (lamp → LampSetting, twin units) to the patched rig of ``scene``.

    Raises LimitError/ConfigError before anything is sent; otherwise returns an
    :class:`ApplyResult` (``success`` False names the lamps that failed and what they failed
    to do, and says what state the rig is in).
    """
    opt = options or Options()
    t0 = time.monotonic()
    targets = lamp_targets(patch, scene, settings)
    outcomes: dict[str, LampOutcome] = {}
    for name, (lp, lamp) in targets.items():
        cmd = lp.device_values(lamp)
        addr = f"{effective_url(lp, opt.backends)} " + (
            f"unit {lp.unit}" if lp.kind == "modbus" else f"dmx {lp.dmx}")
        outcomes[name] = LampOutcome(name=name, kind=lp.kind, address=addr, commanded=cmd,
                                     commanded_twin=lp.twin_values(cmd))
    result = ApplyResult(success=False, message="", lamps=outcomes)
    if opt.dry_run:
        result.requests = dry_run_requests(patch, targets, outcomes, opt)
        result.success, result.message = True, "dry run: nothing sent"
        return result
    buses: dict[tuple[str, str], Bus] = {}
    devices: dict[str, NodeLamp | DmxLamp] = {}
    retry = _Retrier(patch)
    try:
        for name, (lp, _) in targets.items():
            url = effective_url(lp, opt.backends)
            key = (url, lp.kind)
            if key not in buses:
                kw = {"line": lp.bus} if url.startswith("sim") else {}
                buses[key] = open_bus(url, lp.kind, **kw)
                if lp.kind == "dmx":
                    _seed_universe(patch, scene, opt, key, buses[key])
            bus = buses[key]
            devices[name] = NodeLamp(lp, bus) if lp.kind == "modbus" else DmxLamp(lp, bus)
        _run(patch, devices, outcomes, result, retry, opt, buses)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(result.message or "interrupted") from None
    finally:
        for bus in buses.values():
            try:
                bus.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
        result.retries = retry.count
        result.elapsed_s = time.monotonic() - t0
        result.stats = {f"{u} ({k})": b.stats for (u, k), b in buses.items()}
    return result


def _seed_universe(patch: RigPatch, scene: Scene, opt: Options, key: tuple[str, str],
                   bus: Bus) -> None:
    """DMX has no read-back and a fresh universe is all zeros: every lamp patched on this
    universe starts from its configured state, so lamps outside the cue keep it."""
    for name, lp in patch.lamps.items():
        if lp.kind == "dmx" and (effective_url(lp, opt.backends), "dmx") == key:
            dev = DmxLamp(lp, bus)
            data = dev.channel_bytes(lp.device_values(scene.lamp(name)))
            bus.stage(lp.dmx, data)
            bus.commit(lp.dmx, len(data))


def _run(patch: RigPatch, devices: dict[str, NodeLamp | DmxLamp],
         outcomes: dict[str, LampOutcome], result: ApplyResult, retry: _Retrier,
         opt: Options, buses: dict[tuple[str, str], Bus]) -> None:
    phase = "identify"
    tw = time.monotonic()
    try:
        for name, dev in devices.items():
            o = outcomes[name]
            try:
                retry(dev.bus, dev.identify)
                if dev.faults:
                    retry(dev.bus, dev.clear_faults)
            except DeviceError as exc:
                o.error = f"failed to identify: {exc}"
                return _abandon(result, outcomes, name, "identify")
            if isinstance(dev, NodeLamp):
                for m in MOTORS:
                    lo, hi = dev.travel[m]
                    v = o.commanded[m]
                    if not lo <= v <= hi:
                        raise LimitError(f"{m} needs {v} steps, outside the node's travel "
                                         f"limits {lo}..{hi}; nothing was written",
                                         where=f"lamp '{name}'", key=m)
            o.phase = "identified"
        phase = "stage"
        for name, dev in devices.items():
            o = outcomes[name]
            try:
                if isinstance(dev, NodeLamp):
                    words = dev.stage_words(o.commanded, patch.fade_ms, patch.motor_speed,
                                            patch.motor_accel)
                    if opt.per_register:
                        _stage_per_register(dev, words, retry)
                    else:
                        retry(dev.bus, lambda d=dev, w=words: d.stage(w))
                else:
                    data = dev.channel_bytes(o.commanded)
                    retry(dev.bus, lambda d=dev, b=data: d.stage(b))
            except DeviceError as exc:
                o.error = f"failed to stage its setpoints: {exc}"
                return _abandon(result, outcomes, name, "stage")
            o.phase = "staged"
        phase = "commit"
        with _deferred_sigint():
            for name, dev in devices.items():
                o = outcomes[name]
                seq = dev.commit_seq % 65535 + 1
                try:
                    retry(dev.bus, lambda d=dev, s=seq: d.commit(s))
                    dev.commit_seq = seq
                    o.phase, o.state = "committed", "new cue committed"
                except DeviceError as exc:
                    o.error = f"failed to commit: {exc}"
                    o.state = "unknown: the whole old cue or the whole new one"
                result.committed = True
            for bus in buses.values():
                try:
                    retry(bus, bus.flush)
                except DeviceError as exc:
                    for name, dev in devices.items():
                        if dev.bus is bus:
                            outcomes[name].error = f"failed to send the DMX frame: {exc}"
                            outcomes[name].state = "unknown"
        phase = "await"
        _await(patch, devices, outcomes, retry, opt)
        result.wire_s = time.monotonic() - tw
    except KeyboardInterrupt:
        if phase in ("identify", "stage"):
            result.message = "interrupted before commit: nothing changed on the rig"
        elif phase == "await":
            result.message = ("interrupted while lamps were moving: every lamp has its whole "
                              "new cue committed and goes on to it")
        else:
            result.message = "interrupted during commit: each lamp has its whole old or new cue"
        raise
    failed = [n for n, o in outcomes.items() if o.error]
    result.success = not failed
    if failed:
        result.message = "; ".join(f"lamp '{n}' {outcomes[n].error}" for n in failed)
    else:
        result.message = f"applied to {len(outcomes)} lamps"


def _stage_per_register(dev: NodeLamp, words: list[int], retry: _Retrier) -> None:
    """Baseline: one FC06 per register, each read back by its own FC03."""
    for k, w in enumerate(words):
        a = dev.stage_at + k
        retry(dev.bus, lambda a=a, w=w: dev.bus.write_register(dev.unit, a, w))
        back = retry(dev.bus, lambda a=a: dev.bus.read_holding(dev.unit, a, 1))
        if back != [w]:
            raise DeviceError(f"register {a} read back {back}, wrote {w}", device=dev.name)


def _abandon(result: ApplyResult, outcomes: dict[str, LampOutcome], name: str, what: str
             ) -> None:
    for o in outcomes.values():
        o.state = "unchanged (cue abandoned before commit)"
    result.success = False
    result.message = (f"lamp '{name}' {outcomes[name].error}; cue abandoned before commit: "
                      "no lamp was changed")


def _await(patch: RigPatch, devices: dict[str, NodeLamp | DmxLamp],
           outcomes: dict[str, LampOutcome], retry: _Retrier, opt: Options) -> None:
    live = {n: d for n, d in devices.items() if outcomes[n].phase == "committed"}
    deadline = time.monotonic() + patch.timeout_s
    start: dict[str, Poll] = {}
    last: dict[str, Poll] = {}
    pending = dict(live)
    try:
        while pending:
            for name, dev in list(pending.items()):
                o = outcomes[name]
                try:
                    p = retry(dev.bus, dev.poll)
                except DeviceError as exc:
                    o.error = f"failed to report its state after commit: {exc}"
                    o.state = "unknown: the whole old cue or the whole new one"
                    del pending[name]
                    continue
                start.setdefault(name, p)
                last[name] = p
                if p.commit_seq != dev.commit_seq:
                    o.error = (f"did not act on commit {dev.commit_seq} "
                               f"(reports {p.commit_seq})")
                    o.state = "old cue (commit not taken)"
                    del pending[name]
                    continue
                tgt = {k: o.commanded[k] for k in p.targets if k in o.commanded}
                if any(p.targets[k] != v for k, v in tgt.items()):
                    diff = ", ".join(f"{k} {p.targets[k]} (sent {v})" for k, v in tgt.items()
                                     if p.targets[k] != v)
                    o.error = f"took other targets than commanded: {diff}"
                stalls = [f[len("stall_"):] for f in p.faults if f.startswith("stall_")]
                if stalls:  # the node gave up that motor; the others go on to their targets
                    o.error = "failed to move " + ", ".join(
                        f"{m}: motor stalled at {p.values[m]} steps (target {o.commanded[m]})"
                        for m in stalls)
                    o.state = "new cue committed; stalled motor stopped short"
                if not opt.wait or not p.busy:
                    del pending[name]
            if pending:
                if time.monotonic() > deadline:
                    for name in pending:
                        outcomes[name].error = (f"failed to finish moving/fading within "
                                                f"{patch.timeout_s:g} s")
                        outcomes[name].state = "new cue committed; still moving"
                    break
                _progress(opt, start, last, pending, outcomes)
                time.sleep(opt.poll_s)
    finally:
        if opt.progress is not None and start:
            opt.progress.write("\r\033[K")
            opt.progress.flush()
        for name, p in last.items():
            o = outcomes[name]
            o.reported = dict(p.values)
            o.reported_twin = devices[name].patch.twin_values(p.values)
            o.faults = p.faults
            if o.error is None:
                o.phase, o.state = "done", "new cue"
        for name, dev in devices.items():  # DMX lamps report what is being sent
            if isinstance(dev, DmxLamp) and outcomes[name].reported is None:
                p = dev.poll()
                outcomes[name].reported = p.values
                outcomes[name].reported_twin = dev.patch.twin_values(p.values)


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
            dmx.setdefault(effective_url(lp, opt.backends), []).append(
                f"ch {lp.dmx}..{lp.dmx + len(vals) - 1} = {list(vals)} ({name})")
    for url, parts in dmx.items():
        out.append(f"{url}: Enttec label 6 send DMX, start code 0 + 512 channels: "
                   + "; ".join(parts) + "; other channels unchanged")
    for name, (lp, _) in targets.items():
        if lp.kind == "modbus":
            url = effective_url(lp, opt.backends)
            out.append(f"{url} unit {lp.unit} ({name}): FC04 read input {status_at}.."
                       f"{n_in - 1} (poll until motion and fade end)")
    return out


class _FakeDmx:
    def __init__(self, lp: LampPatch) -> None:
        self.patch = lp


def describe_twin(values: dict[str, Any] | None) -> str:
    """Twin-unit values as text: level, cone_deg [°], doors_deg [°]."""
    if not values:
        return "-"
    parts = [f"level {values['level']:.4f}"]
    if "cone_deg" in values:
        parts.append(f"cone {values['cone_deg']:.2f}°")
    if "doors_deg" in values:
        d = values["doors_deg"]
        parts.append("doors " + "/".join(f"{d[k]:.1f}" for k in ("x_min", "x_max", "y_min",
                                                                 "y_max")) + "°")
    return ", ".join(parts)


def reported_settings(result: ApplyResult, scene: Scene) -> dict[str, LampSetting]:
    """The device-reported state as twin settings (for predicting what the rig really does)."""
    import dataclasses

    from twin.scene import Doors
    out: dict[str, LampSetting] = {}
    for name, o in result.lamps.items():
        tw = o.reported_twin
        if not tw:
            continue
        lamp = scene.lamp(name)
        cone = math.radians(tw["cone_deg"]) if "cone_deg" in tw and lamp.cone is not None \
            else None
        doors = None
        if "doors_deg" in tw and lamp.doors is not None:
            base = lamp.doors or Doors()
            doors = dataclasses.replace(base, **{k: math.radians(v)
                                                 for k, v in tw["doors_deg"].items()})
        out[name] = LampSetting(level=min(max(tw["level"], 0.0), 1.0), cone=cone, doors=doors)
    return out


def progress_stream() -> Any:
    """sys.stdout when it is a terminal (for the progress line), else None."""
    return sys.stdout if sys.stdout.isatty() else None
