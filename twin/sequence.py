"""The measurement sequence of a calibration: which lamps at which levels, and where to hold
the meter — the fewest readings that determine every lamp's gain, dimmer exponent and aim,
and the ambient (the parameters of :mod:`twin.calibration`).

Notes
-----
Light-sensor practice (GUIDE §7): a dark reading first (every lamp off: the ambient alone),
then each lamp alone at full and at lower levels, then a typical cue (the scene's own
settings). In a lamp's steps the targets it lights (at least 10 % of what it gives its
brightest target) are read too. A lamp alone at full gives its gain; two lower levels give
its dimmer exponent (o^γ at o < 1); places on both sides of its axis, in both lamp-frame
directions, give its aim: U changes fastest with the aim near the beam's 50 % angle θ50 =
arccos(0.5^(1/c)), so the places sit at θ = min(0.7 θ50, 0.6 θ_clear) off the axis, with
θ_clear the nearest cone or door edge, on the plane normal to the aim through the lamp's aim
point, the meter facing the lamp. The lamp's aim point is the point of its axis nearest to
the target closest to the axis (or the axis 3 m out when no target is in its beam).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.direct import pack_lamps, target_arrays, unit_contributions
from twin.scene import Lamp, LampSetting, Scene, Vec3

#: levels of the lamp-alone readings
LEVELS = (1.0, 0.5, 0.25)
#: a target counts as lit by a lamp (and is read in its lamp-alone steps) when it gets at
#: least this share of the most the lamp gives any target
LIT_SHARE = 0.1
#: rough time by hand [s]: setting the rig to a new state, and one meter reading
STATE_S = 20.0
PLACE_S = 15.0


@dataclass(frozen=True)
class Place:
    """Where to hold the meter: a config ``target`` (its name), or a point ``name`` with a
    ``position`` [m] and the meter's ``normal`` (the way its sensor faces)."""

    name: str
    position: Vec3
    normal: Vec3
    target: bool


@dataclass(frozen=True)
class Step:
    """One rig state of the sequence and the places to read in it."""

    title: str
    settings: dict[str, LampSetting]
    places: tuple[Place, ...]


def design_sequence(scene: Scene, levels: tuple[float, ...] = LEVELS) -> tuple[Step, ...]:
    """The calibration sequence for ``scene`` (see the module Notes)."""
    pts, nrm = target_arrays(scene.targets)
    targets = [Place(t.name, t.position, tuple(float(v) for v in nrm[i]), True)
               for i, t in enumerate(scene.targets)]
    off = {lp.name: LampSetting(level=0.0) for lp in scene.lamps}
    steps = [Step("dark: every lamp off (ambient only)", dict(off), tuple(targets))]
    full = [replace_level(lp) for lp in scene.lamps]
    U = unit_contributions(pts, nrm, pack_lamps(full)) if len(pts) else \
        np.zeros((0, len(full)))
    for li, lamp in enumerate(full):
        col = U[:, li]
        lit = [targets[i] for i in np.flatnonzero((col > 0) & (col >= LIT_SHARE * col.max(
            initial=0.0)))]
        beam = beam_places(lamp, scene)
        for lv in levels:
            st = dict(off)
            st[lamp.name] = LampSetting(level=lv)
            steps.append(Step(f"'{lamp.name}' alone at level {lv:g}", st,
                              tuple(beam + lit)))
    steps.append(Step("typical cue: the config's own settings", scene.settings(),
                      tuple(targets)))
    return tuple(steps)


def replace_level(lamp: Lamp, level: float = 1.0) -> Lamp:
    from dataclasses import replace

    return replace(lamp, level=level)


def aim_distance(lamp: Lamp, scene: Scene) -> float:
    """Distance [m] along the aim to the lamp's aim point (module Notes)."""
    z = lamp.frame()[2]
    best, dist = math.inf, 3.0
    for t in scene.targets:
        v = np.asarray(t.position, float) - np.asarray(lamp.position, float)
        along = float(v @ z)
        if along <= 0:
            continue
        off = math.degrees(math.atan2(float(np.linalg.norm(v - along * z)), along))
        if off < best:
            best, dist = off, along
    return dist if best < 60.0 else 3.0


def clear_angle(lamp: Lamp) -> float:
    """Angle [°] from the axis to the nearest hard or soft edge of cone or doors (90 if
    none)."""
    edges = [90.0]
    if lamp.cone is not None:
        edges.append(math.degrees(lamp.cone - lamp.cone_soft))
    if lamp.doors is not None:
        soft = math.degrees(lamp.doors.soft)
        edges += [abs(math.degrees(v)) - soft for v in lamp.doors.limits()]
    return max(min(edges), 0.0)


def beam_places(lamp: Lamp, scene: Scene) -> list[Place]:
    """The beam centre and four places across the beam (±x, ±y of the lamp frame), on the
    plane normal to the aim through the aim point, the meter facing the lamp."""
    f = lamp.frame()
    c = lamp.concentration
    w50 = math.degrees(math.acos(0.5 ** (1.0 / c))) if c > 0 else 60.0
    theta = math.radians(min(0.7 * w50, 0.6 * clear_angle(lamp)))
    dist = aim_distance(lamp, scene)
    pos = np.asarray(lamp.position, float)
    facing = tuple(float(v) for v in -f[2])
    out = [Place(f"{lamp.name} beam centre", _r(pos + dist * f[2]), facing, False)]
    t = math.tan(theta)
    for label, d in (("+x", f[0]), ("-x", -f[0]), ("+y", f[1]), ("-y", -f[1])):
        p = pos + dist * (f[2] + t * d)
        out.append(Place(f"{lamp.name} beam {label} {math.degrees(theta):.0f}°", _r(p),
                         facing, False))
    return out


def _r(v: np.ndarray) -> Vec3:
    return tuple(round(float(x), 3) for x in v)  # type: ignore[return-value]


def hand_time_s(steps: tuple[Step, ...]) -> float:
    """Rough time [s] to make the readings by hand (:data:`STATE_S`, :data:`PLACE_S`)."""
    return len(steps) * STATE_S + sum(len(s.places) for s in steps) * PLACE_S
