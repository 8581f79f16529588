"""What an apply knows about a DMX universe without read-back: the frame it last sent (kept
in the state directory), a blackout's slot values, the motors' estimated travel time, and
the note that says what the report of a DMX bus can and cannot vouch for.

DMX is one-way: a receiver never says what it holds or where a moving head's motors are.
So ``rig apply`` remembers the universe it sent last (one 512-byte file per bus in
``$LAMPRIG_STATE_DIR``, :func:`remember`/:func:`recall`); a blackout keeps every slot but
the intensities at that frame, and the wait for motors starts from it (without it, from
the whole travel: the worst case). The in-process simulated universes are their own
memory (:class:`rig.devices.sim.SimUniverse`) and report where their motors are.
"""

from __future__ import annotations

import os
from pathlib import Path

from rig.buslock import bus_identity
from rig.devices import BusUrl
from rig.dmx_fixture import blackout
from rig.journal import state_dir
from rig.patch import LampPatch
from twin.wording import count


def memory_path(url: str) -> Path | None:
    """The file holding the frame last sent on the DMX bus ``url`` (None: the sim)."""
    name = bus_identity(url)
    return None if name is None else state_dir() / f"dmx-last-{name}"


def remember(url: str, frame: bytes) -> None:
    """Keep ``frame`` (512 slots) as the last one sent on ``url`` (best effort)."""
    path = memory_path(url)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(bytes(frame))
        os.replace(tmp, path)
    except OSError:
        pass  # the next blackout or wait then starts from the config / the worst case


def recall(url: str) -> bytes | None:
    """The frame last sent on ``url`` by an apply on this host, or None."""
    path = memory_path(url)
    try:
        data = path.read_bytes() if path is not None else b""
    except OSError:
        return None
    return data if len(data) == 512 else None


def lamp_slots(lp: LampPatch, frame: bytes) -> dict[str, int]:
    """A lamp's device values (as commanded keys) read from a whole universe ``frame``."""
    raw = frame[lp.first_channel - 1:lp.first_channel - 1 + lp.footprint]
    if lp.fixture is not None:
        return lp.fixture.values(raw)
    w = 2 if lp.bits == 16 else 1
    vals = [int.from_bytes(raw[i:i + w], "big") for i in range(0, len(raw), w)]
    return dict(zip(("level", "zoom"), vals, strict=False))


def blackout_values(lp: LampPatch, base: dict[str, int]) -> dict[str, int]:
    """A DMX lamp's values in a blackout: every intensity slot (parked ones too) 0, every
    other slot as in ``base`` (the values last sent or commanded, the park already merged
    into them); a park that holds (``park_mode = "hold"``) holds its non-intensity slots."""
    if lp.fixture is None:
        return {**base, "level": 0}
    fm = lp.fixture
    held = fm.park if fm.park_mode == "hold" else {}
    return blackout({**base, **held}, fm.intensity_names())


def motion_estimate(lp: LampPatch, before: bytes | None, commanded: dict[str, int]
                    ) -> float:
    """Seconds [s] a fixture lamp's motors need from the frame ``before`` (None: unknown,
    the whole travel of every axis) to ``commanded``; 0 for a lamp without motors."""
    fm = lp.fixture
    if fm is None or not fm.motor_span():
        return 0.0
    start = None if before is None else lamp_slots(lp, before)
    return fm.travel_time(start, commanded)


def dmx_note(label: str, url: BusUrl, packets: int, waited: str = "") -> str:
    """What a DMX bus's report vouches for: DMX has no read-back. ``label`` names the bus
    in the output, ``url`` is the bus it was opened as, ``waited`` says how motors were
    waited for."""
    if url.scheme == "sim":
        text = (f"{label}: DMX has no read-back; 'device-reported' is what the simulated "
                "receivers got, and where their motors are")
    else:
        text = (f"{label}: DMX has no read-back; 'device-reported' is what was sent "
                f"({count(packets, 'packet')}), not what the fixtures did")
    return text + (f"; {waited}" if waited else "")


def waited_text(estimates: dict[str, tuple[float, bool]]) -> str:
    """The note part for motors on a bus without a simulated receiver: lamp → (estimated
    seconds, start known)."""
    moving = {n: e for n, e in estimates.items() if e[0] > 0}
    if not moving:
        return ""
    parts = [f"{n} {t:.2f} s" + ("" if known else " (start unknown: whole travel)")
             for n, (t, known) in moving.items()]
    return ("waited for the motors the travel time estimated from the slew rates, not "
            "confirmed by the fixtures: " + ", ".join(parts))


__all__ = ["blackout_values", "dmx_note", "lamp_slots", "memory_path",
           "motion_estimate", "recall", "remember", "waited_text"]
