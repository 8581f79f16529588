"""The console's state in twin units, and the one path every change is checked on.

The *faders* are a :class:`twin.scene.Scene`: the config's lamps at the operator's levels,
cones, doors and flaps. What goes to the rig is the *output* (:func:`output_scene`): per lamp
the fader level times the grand master, a parked lamp at its park level instead, every lamp
at 0 in blackout (blackout overrides park), kept inside the patch's level range.

A change arrives as a settings-file lamp object (``{"level": 0.5, "cone_deg": 20,
"doors_deg": {"x_min": -25}, "flaps": {...}}``) and is read by the same parser as a
settings file (:func:`rig.settings.parse_settings`), then checked against the patch as
`rig apply` checks a cue (:func:`rig.apply.lamp_targets`, the patch's device ranges): the
same one-line messages, raised before anything changes.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from rig.apply import lamp_targets
from rig.errors import ConfigError
from rig.patch import DOORS, RigPatch
from rig.settings import parse_settings
from twin.scene import Doors, Lamp, LampSetting, Scene

#: the lamp keys a change may carry (a settings file's)
LAMP_KEYS = ("level", "cone_deg", "doors_deg", "flaps")


class UnknownLamp(ConfigError):
    """A change names a lamp the config does not have (HTTP 404)."""


def lamp_json(lamp: Lamp) -> dict[str, Any]:
    """A lamp's changeable state as JSON: level [1], cone_deg [°] (None: no cone), doors_deg
    {x_min, x_max, y_min, y_max} [°] (None: no doors)."""
    d = lamp.doors
    return {"level": float(lamp.level),
            "cone_deg": None if lamp.cone is None else round(math.degrees(lamp.cone), 9),
            "doors_deg": None if d is None else {
                k: round(math.degrees(v), 9) for k, v in zip(DOORS, d.limits(), strict=True)}}


def check_change(scene: Scene, base: Scene, patch: RigPatch | None, name: str, body: Any,
                 where: str) -> Lamp:
    """Lamp ``name`` of ``scene`` after the change ``body``: ConfigError (LimitError,
    UnknownLamp) with the CLI's one-line message if it cannot be sent. ``base`` is the
    config's scene: what a device that is not patched must keep."""
    if name not in {lp.name for lp in scene.lamps}:
        raise UnknownLamp("no lamp of this name in the config", file=where,
                          where=f"lamp '{name}'")
    if not isinstance(body, dict) or not body:
        raise ConfigError("must be a JSON object with some of " + ", ".join(LAMP_KEYS),
                          file=where, where=f"lamp '{name}'")
    setting = parse_settings({"lamps": {name: body}}, where, scene)[name]
    lamp = scene.with_settings({name: setting}).lamp(name)
    check_devices(base, patch, {name: full_setting(lamp)})
    return lamp


def full_setting(lamp: Lamp) -> LampSetting:
    """Everything the rig can change on ``lamp``, as a setting."""
    return LampSetting(level=lamp.level, cone=lamp.cone, flaps=lamp.flaps, doors=lamp.doors)


def check_devices(scene: Scene, patch: RigPatch | None, settings: dict[str, LampSetting]
                  ) -> None:
    """Refuse what the patched devices cannot do (as `rig apply` does); without a patch
    (twin only) everything the twin accepts is fine."""
    if patch is None:
        return
    for lp, lamp in lamp_targets(patch, scene, settings).values():
        lp.device_values(lamp)


def output_level(lamp: str, level: float, *, grand_master: float, blackout: bool,
                 park: float | None, patch: RigPatch | None) -> float:
    """What the rig gets for a fader ``level`` [1] (see the module)."""
    if blackout:
        out = 0.0
    elif park is not None:
        out = park
    else:
        out = level * grand_master
    lp = None if patch is None else patch.lamps.get(lamp)
    if lp is not None:
        out = min(max(out, lp.level_min), lp.level_max)
    return float(min(max(out, 0.0), 1.0))


def output_scene(faders: Scene, *, grand_master: float, blackout: bool,
                 parks: dict[str, float], patch: RigPatch | None) -> Scene:
    """The scene the rig is asked for: the faders through grand master, park, blackout."""
    return replace(faders, lamps=tuple(
        replace(lp, level=output_level(lp.name, lp.level, grand_master=grand_master,
                                       blackout=blackout, park=parks.get(lp.name),
                                       patch=patch))
        for lp in faders.lamps))


def lerp_lamp(a: Lamp, b: Lamp, f: float) -> Lamp:
    """Lamp ``a`` a fraction ``f`` [0..1] of the way to ``b``: level, cone and each door
    limit linear (a cone or doors only one end has jumps at the end)."""
    level = a.level + (b.level - a.level) * f
    cone = b.cone if a.cone is None or b.cone is None or f >= 1.0 else \
        a.cone + (b.cone - a.cone) * f
    doors = b.doors
    if a.doors is not None and b.doors is not None and f < 1.0:
        doors = Doors(*(x + (y - x) * f for x, y in zip(a.doors.limits(), b.doors.limits(),
                                                          strict=True)), soft=b.doors.soft)
    return replace(b, level=level, cone=cone, doors=doors, flaps=b.flaps if f >= 1.0 else a.flaps)


def lerp_scene(a: Scene, b: Scene, f: float) -> Scene:
    """Scene ``a`` a fraction ``f`` of the way to ``b`` (same lamps)."""
    return replace(b, lamps=tuple(lerp_lamp(x, y, f) for x, y in zip(a.lamps, b.lamps,
                                                                       strict=True)))


def check_unit(value: Any, what: str, where: str) -> float:
    """``value`` as a number in 0..1, else ConfigError naming ``where`` and ``what``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise ConfigError(f"must be a number in 0..1, got {value!r}", file=where, key=what)
    return float(value)
