"""What happened to each lamp of a cue and what it holds now: :class:`LampOutcome`, the
words of its ``state``, and the rules that give them from what the lamp reports.

The rules are pure: they read a lamp's report (:class:`rig.devices.lamps.Poll`: the commit
sequence and targets read back) and how its commit requests ended, and label the lamp new
cue, old cue, or unknown — unknown only when neither a reply nor a read-back tells.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rig.devices.lamps import DmxLamp, NodeLamp, Poll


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


# what each lamp holds, as reported in LampOutcome.state
UNCHANGED = "unchanged (cue abandoned before commit)"
NEW = "new cue"
NEW_COMMITTED = "new cue committed"
OLD = "old cue (commit not taken)"
UNKNOWN = "unknown: the whole old cue or the whole new one"


def label_commit(o: LampOutcome, dev: NodeLamp, old: int, tries: list[str], p: Poll | None
                  ) -> None:
    """The true state of a lamp whose commit failed: from its commit sequence read back
    (``old`` before the commit), else from how its commit requests ended; "unknown" only
    when neither tells."""
    new = dev.commit_seq
    if p is not None and p.commit_seq == new:
        o.phase, o.state, o.error = "committed", NEW_COMMITTED, None  # only the reply was lost
    elif p is not None and p.commit_seq == old:
        o.state = "old cue (" + ("commit refused" if tries and all(
            t.startswith("refused") for t in tries) else "commit not taken") + ")"
    elif p is not None:
        o.state = (f"unknown: commit sequence {p.commit_seq} is neither the old {old} nor "
                   f"the new {new} (another controller?)")
    elif "acked" in tries:
        o.phase, o.state = "committed", "new cue committed (acknowledged); no read-back"
    elif tries and all(t.startswith("refused") for t in tries):
        o.state = "old cue (commit refused; no read-back)"
    else:
        o.state = UNKNOWN
    if p is not None:
        fill_report(o, dev, p)


def fill_report(o: LampOutcome, dev: NodeLamp | DmxLamp, p: Poll) -> None:
    o.reported = dict(p.values)
    o.reported_twin = dev.patch.twin_values(p.values)
    o.faults = p.faults


def report_after_interrupt(o: LampOutcome, dev: NodeLamp, p: Poll | None) -> None:
    """After an interruption: the lamp's state from one read-back."""
    if p is None:
        if o.phase != "committed":
            o.state = UNKNOWN
        return
    fill_report(o, dev, p)
    if p.commit_seq == dev.commit_seq and o.phase in ("committed", "staged"):
        o.phase, o.error = "committed", None
        o.state = NEW_COMMITTED + ("; still moving" if p.busy else "")
    elif o.phase == "staged":
        o.state = OLD


def cue_summary(outcomes: dict[str, LampOutcome]) -> str:
    """Which lamps hold which cue, for the closing message."""
    groups: dict[str, list[str]] = {}
    for n, o in outcomes.items():
        key = ("new cue" if o.state.startswith("new cue") else
               "old cue" if o.state.startswith(("old cue", "unchanged")) else "unknown")
        groups.setdefault(key, []).append(n)
    return "; ".join(f"{k}: {', '.join(v)}" for k, v in groups.items())


def judge_poll(o: LampOutcome, dev: NodeLamp | DmxLamp, p: Poll) -> bool:
    """Check one report against the cue; True when there is nothing more to wait for."""
    if p.commit_seq != dev.commit_seq:
        o.error = f"did not act on commit {dev.commit_seq} (reports {p.commit_seq})"
        o.state = OLD
        return True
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
        o.state = NEW_COMMITTED + "; stalled motor stopped short"
    return False
