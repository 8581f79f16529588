"""Reading the lighting brief: the config's [brief] section and the wish keys of [[targets]].

Registered as ``SECTION_PARSERS["brief"]``; ``Config.brief`` also builds a brief for a
config without a [brief] section (the targets' own ``lux`` keys are the simplest wishes).
Angles are degrees here and radians in the returned :class:`twin.plan.brief.Brief`.
Every mistake is a ConfigError naming the file, the object and the key. Keys: docs/config.md.
"""

from __future__ import annotations

import math
from typing import Any

from rig.section import Section
from twin.plan.brief import (
    DOOR_FIELDS,
    FLAP_FIELDS,
    Band,
    Brief,
    Budget,
    LampFreedom,
    LuxWish,
    Ratio,
    Spill,
    Uniformity,
)

#: wish keys a [[targets]] table may carry (registered in rig.config.EXTRA_TARGET_KEYS)
TARGET_KEYS = ("lux_min", "lux_max", "measure", "weight", "hard")
MOVABLE = ("level", "cone", "doors", "flaps", "aim")
MEASURES = ("normal", "cylindrical")
#: device limits when neither the [rig] patch nor the brief gives them
DEFAULT_DOORS_DEG = ((-90.0, 0.0), (0.0, 90.0), (-90.0, 0.0), (0.0, 90.0))
DEFAULT_CONE_DEG = (1.0, 60.0)
DEFAULT_LEVEL_STEP = 1.0 / 65535.0  # a 16-bit dimmer


def parse_brief(s: Section, cfg: Any) -> Brief:
    """[brief] (with the wish keys of every [[targets]] table) → :class:`Brief`."""
    scene = cfg.scene
    targets = {t.name: t for t in scene.targets}
    wishes: list[Any] = []
    for i, raw in enumerate(cfg.raw.get("targets", []) or []):
        if isinstance(raw, dict):
            wishes += _target_wishes(Section(raw, cfg.path, _target_where(raw, i)), targets)
    for t in s.tables("ratio", "ratio"):
        wishes.append(_ratio(t, targets, wishes))
    for t in s.tables("uniformity", "uniformity"):
        names = _names(t, "targets", targets, least=2)
        u0 = t.number("min", lo=0.0, hi=1.0)
        wishes.append(Uniformity(name=t.string("name", "uniformity"), targets=names, u0=u0,
                                 **_common(t, hard=True)))
        t.finish()
    for t in s.tables("spill", "spill"):
        names = _names(t, "targets", targets, least=1)
        lux_max = t.number("lux_max", lo=0.0)
        wishes.append(Spill(name=t.string("name", "spill"), targets=names, lux_max=lux_max,
                            **_common(t, hard=True)))
        t.finish()
    move = _move(s, "move", ["level"])
    budget = Budget(max_output=s.number("max_output", None, lo=0.0),
                    max_power_w=s.number("max_power_w", None, lo=0.0))
    lamp_secs = s.table("lamps", {}, where="[brief.lamps]") or Section({}, s.file, "")
    limits = _device_limits(cfg)
    lamps = []
    for lp in scene.lamps:
        sub = None
        if lamp_secs.has(lp.name):
            sub = lamp_secs.table(lp.name, where=f"[brief.lamps.{lp.name}]")
        lamps.append(_freedom(lp, sub, move, limits.get(lp.name, {}), s))
    unknown = sorted(set(lamp_secs.keys()) - {lp.name for lp in scene.lamps})
    if unknown:
        raise lamp_secs.error(unknown[0], "no lamp of this name in the config")
    brief = Brief(
        wishes=tuple(wishes), lamps=tuple(lamps), budget=budget,
        least_change=s.number("least_change", 0.0, lo=0.0),
        least_motion=s.number("least_motion", 0.0, lo=0.0) * (180.0 / math.pi) ** 2,
        tolerance=s.number("tolerance_pct", 1.0, lo=0.0, hi=100.0) / 100.0,
        plan_soft=math.radians(s.number("soft_deg", 2.0, lo=0.0, lo_open=True, hi=45.0)),
        starts=s.integer("starts", 3, lo=1, hi=20),
        max_iter=s.integer("max_iter", 200, lo=1),
    )
    s.finish()
    return brief


def _target_where(raw: dict, i: int) -> str:
    name = raw.get("name")
    return f"target '{name}'" if isinstance(name, str) else f"target #{i + 1}"


def _common(t: Section, hard: bool) -> dict[str, Any]:
    return {"measure": t.string("measure", "normal", choices=MEASURES),
            "weight": t.number("weight", 1.0, lo=0.0, lo_open=True),
            "hard": t.boolean("hard", hard)}


def _target_wishes(t: Section, targets: dict) -> list[Any]:
    name = t.raw("name")
    lux = t.number("lux", None, lo=0.0)
    lo = t.number("lux_min", None, lo=0.0)
    hi = t.number("lux_max", None, lo=0.0)
    if lo is not None and hi is not None and lo > hi:
        raise t.error("lux_min", f"must be <= lux_max ({hi:g}), got {lo:g}")
    if lux is not None and ((lo is not None and lux < lo) or (hi is not None and lux > hi)):
        raise t.error("lux", f"{lux:g} lies outside lux_min..lux_max")
    measure = t.string("measure", "normal", choices=MEASURES)
    weight = t.number("weight", 1.0, lo=0.0, lo_open=True)
    hard = t.boolean("hard", False)
    out: list[Any] = []
    if lux is not None:
        out.append(LuxWish(name, lux, measure=measure, weight=weight, hard=hard))
    if lo is not None or hi is not None:
        out.append(Band(name, lux_min=lo, lux_max=hi, measure=measure, weight=weight))
    return out


def _names(t: Section, key: str, targets: dict, least: int) -> tuple[str, ...]:
    v = t.raw(key)
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise t.error(key, "must be a list of target names")
    if len(v) < least:
        raise t.error(key, f"needs at least {least} target{'s' if least > 1 else ''}")
    unknown = [x for x in v if x not in targets]
    if unknown:
        raise t.error(key, f"names unknown target{'s' if len(unknown) > 1 else ''}: "
                      + ", ".join(f"'{x}'" for x in unknown))
    if len(set(v)) != len(v):
        raise t.error(key, "names a target twice")
    return tuple(v)


def _ratio(t: Section, targets: dict, wishes: list[Any]) -> Ratio:
    names = _names(t, "targets", targets, least=2)
    if len(names) != 2:
        raise t.error("targets", 'a ratio names exactly two targets, e.g. ["key-side", '
                      '"fill-side"]')
    a, b = names
    raw = t.raw("ratio")
    if isinstance(raw, str):
        parts = raw.replace(" ", "").split(":")
        try:
            pa, pb = (float(x) for x in parts)
        except ValueError:
            raise t.error("ratio", f"must be a number or 'a:b' like '2:1', got '{raw}'") from None
    else:
        pa, pb = t.check_number("ratio", raw), 1.0
    if not (math.isfinite(pa) and math.isfinite(pb)) or pa <= 0 or pb <= 0:
        raise t.error("ratio", "both sides must be finite and > 0 (a ratio with a zero side "
                      "asks for darkness: use lux_max on the target instead)")
    lux = {w.target: w.lux for w in wishes if isinstance(w, LuxWish)}
    for name in (a, b):
        if lux.get(name) == 0.0:
            raise t.error("ratio", f"target '{name}' wishes 0 lux: no ratio can hold")
    common = _common(t, hard=False)
    t.finish()
    return Ratio(a, b, pa / pb, **common)


def _move(s: Section, key: str, default: list[str]) -> list[str]:
    v = s.raw(key, default)
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise s.error(key, f"must be a list of {', '.join(MOVABLE)}")
    bad = [x for x in v if x not in MOVABLE]
    if bad:
        raise s.error(key, f"'{bad[0]}' cannot move (choose from {', '.join(MOVABLE)})")
    return list(v)


def _range(s: Section, key: str, v: Any, lo: float | None = None, hi: float | None = None,
           ) -> tuple[float, float]:
    vec = s.check_vector(key, v, n=2, lo=lo, hi=hi)
    if vec[0] > vec[1]:
        raise s.error(key, f"range must run low to high, got [{vec[0]:g}, {vec[1]:g}]")
    return vec[0], vec[1]


def _device_limits(cfg: Any) -> dict[str, dict]:
    """Per-lamp device limits from the [rig] patch (empty without one)."""
    from rig.patch import device_limits

    return device_limits(cfg)


def _lim(limits: dict, *keys: str) -> Any:
    for k in keys:
        if limits.get(k) is not None:
            return limits[k]
    return None


def _freedom(lp: Any, sub: Section | None, move_default: list[str], limits: dict,
             top: Section) -> LampFreedom:
    t = sub if sub is not None else Section({}, top.file, f"[brief.lamps.{lp.name}]")
    move = _move(t, "move", move_default) if t.has("move") else move_default
    level = (_range(t, "level", t.raw("level"), 0.0, 1.0) if t.has("level")
             else tuple(_lim(limits, "level") or (0.0, 1.0)))
    level_step = t.number("level_step", None, lo=0.0, hi=1.0)
    if level_step is None:
        level_step = float(_lim(limits, "level_step") or DEFAULT_LEVEL_STEP)
    cone = doors = flaps = None
    cone_step = math.radians(t.number("cone_step_deg", None, lo=0.0)
                             or float(_lim(limits, "cone_step_deg") or 0.0))
    door_step = math.radians(t.number("doors_step_deg", None, lo=0.0)
                             or float(_lim(limits, "doors_step_deg") or 0.0))
    flap_step = t.number("flaps_step_m", 0.0, lo=0.0)
    if "cone" in move:
        if t.has("cone_deg"):
            c = _range(t, "cone_deg", t.raw("cone_deg"), 0.0, 89.9)
        else:
            c = tuple(_lim(limits, "cone_deg") or DEFAULT_CONE_DEG)
        cone = (math.radians(c[0]), math.radians(c[1]))
    elif t.has("cone_deg"):
        raise t.error("cone_deg", "a cone range needs \"cone\" in 'move'")
    if "doors" in move:
        given = t.table("doors_deg", None, where=f"[brief.lamps.{lp.name}]: doors_deg")
        dev = _lim(limits, "doors_deg") or {}
        rngs = []
        for i, k in enumerate(DOOR_FIELDS):
            if given is not None and given.has(k):
                r = _range(given, k, given.raw(k), -89.9, 89.9)
            else:
                r = tuple(dev.get(k, DEFAULT_DOORS_DEG[i]))
            rngs.append((math.radians(r[0]), math.radians(r[1])))
        if given is not None:
            given.finish()
        doors = tuple(rngs)
    elif t.has("doors_deg"):
        raise t.error("doors_deg", "door ranges need \"doors\" in 'move'")
    if "flaps" in move:
        given = t.table("flaps", None, where=f"[brief.lamps.{lp.name}]: flaps")
        if given is None:
            raise t.error("flaps", "moving flaps needs their ranges, e.g. "
                          "flaps = { y_max = [0.5, 3.0] } [m]")
        flaps = tuple(_range(given, k, given.raw(k)) if given.has(k) else None
                      for k in FLAP_FIELDS)
        given.finish()
    elif t.has("flaps"):
        raise t.error("flaps", "flap ranges need \"flaps\" in 'move'")
    watts = t.number("watts", 1.0, lo=0.0)
    yoke = limits.get("yoke") if "aim" in move else None
    if "aim" in move and yoke is None:
        raise t.error("move", "\"aim\" needs a moving light: a lamp patched with a fixture "
                      "profile that has Pan and Tilt")
    t.finish()
    return LampFreedom(lamp=lp.name, level=level if "level" in move else None, cone=cone,
                       doors=doors, flaps=flaps, level_step=level_step, cone_step=cone_step,
                       door_step=door_step, flap_step=flap_step, watts=watts, aim=yoke,
                       pan_step=math.radians(float(limits.get("pan_step_deg") or 0.0)),
                       tilt_step=math.radians(float(limits.get("tilt_step_deg") or 0.0)))

