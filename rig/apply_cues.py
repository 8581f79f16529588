"""Several cues applied at once, merged as a console merges its playbacks.

``rig apply A.json B.json`` fires A, then B: where both set a lamp's level the higher wins
(highest-takes-precedence, HTP: intensity), and every other field (cone, flaps, doors, aim)
is the one of the later cue that sets it (latest-takes-precedence, LTP). A field no cue
sets stays as configured. This is the merge of ETC Eos and grandMA for intensity and for
non-intensity parameters. A ``park`` in the patch meets the merged cue slot by slot
(:meth:`rig.dmx_fixture.FixtureMap.with_park`): by default HTP on intensity and LTP on the
rest with the park the earlier source (so it needs :func:`cue_fields`, what the cue sets),
or with ``park_mode = "hold"`` over every cue, as a console's park does.

Notes
-----
HTP is taken on the twin level, before the patch maps it to device units: every patch map
of a level is monotonic (``lo + round(level · (hi − lo))``), so the higher level is the
higher DMX intensity value, and Modbus lamps merge by the same rule.
"""

from __future__ import annotations

from dataclasses import replace

from twin.scene import LampSetting

LTP_FIELDS = ("cone", "flaps", "doors", "aim")


def cue_fields(st: LampSetting | None) -> frozenset[str]:
    """The fields a (merged) cue's setting ``st`` sets: level and the LTP fields not None."""
    if st is None:
        return frozenset()
    return frozenset(f for f in ("level", *LTP_FIELDS) if getattr(st, f) is not None)


def merge_cues(cues: list[dict[str, LampSetting]]) -> dict[str, LampSetting]:
    """The settings of ``cues`` (fired in this order) merged: level HTP, the rest LTP."""
    out: dict[str, LampSetting] = {}
    for cue in cues:
        for name, st in cue.items():
            old = out.get(name)
            if old is None:
                out[name] = st
                continue
            levels = [v for v in (old.level, st.level) if v is not None]
            later = {f: getattr(st, f) for f in LTP_FIELDS if getattr(st, f) is not None}
            out[name] = replace(old, level=max(levels) if levels else None, **later)
    return out
