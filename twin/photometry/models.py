"""Which intensity model each photometric lamp of a scene uses: its table or its Warn surrogate.

"Model only what a scene requires", applied to the lamp: ``photometry_model = "warn"`` always
uses the surrogate (:func:`twin.photometry.surrogate.fit_surrogate`), ``"table"`` (the
default) the file's table, and ``"auto"`` the surrogate where, at the scene's targets, the
error it brings stays within the scene's tolerance, else the table.

Notes
-----
The error of a lamp's surrogate at target t is |E_w,l(t) − E_table,l(t)|, the difference of
that lamp's direct illuminance (cone, doors, flaps, attenuation and level as configured; no
occlusion: shadows scale both models alike) under the two models. It is judged against the
target's total direct illuminance with every lamp's table, E(t) (ambient left out). The
auto lamps are taken in the order of their largest relative error, smallest first, and one
gets its surrogate while, at every target, the sum of the errors of the surrogates chosen so
far stays ≤ tolerance × E(t). So the scene's prediction with the chosen models differs from
the all-table prediction by at most the tolerance at every target (triangle inequality). A
target that no lamp lights (E = 0) constrains nothing. Without a tolerance "auto" keeps the
table. The choice is made at the scene's levels: a plan that changes levels a lot can move a
target's share between lamps (the planner's reported numbers use the models chosen here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from twin.photometry.surrogate import fit_surrogate
from twin.scene import Lamp, Scene


@dataclass(frozen=True)
class ModelChoice:
    """One photometric lamp's model: ``lamp``, ``asked`` ("table", "warn", "auto"),
    ``model`` ("table" or "warn"), ``error`` the largest relative error at the targets the
    surrogate brings (None when not evaluated), ``why`` a sentence."""

    lamp: str
    asked: str
    model: str
    error: float | None
    why: str


def lamp_model(lamp: Lamp) -> str:
    """The intensity model ``lamp`` is evaluated with: "table" (its measured table), "Warn
    surrogate" (a photometric lamp given its fitted Warn lobe: photometry_model "warn", or
    "auto" that chose it) or "Warn" (a Warn lamp of the config)."""
    if lamp.photometry is not None:
        return "table"
    return "Warn surrogate" if lamp.photometry_model in ("warn", "auto") else "Warn"


def models_text(lamps: tuple[Lamp, ...] | list[Lamp]) -> str:
    """Which lamps use which model, for an explanation: "table for 'key', 'cyc'; Warn for
    'fill'" (the models in the order table, Warn surrogate, Warn; "no lamps" without)."""
    by: dict[str, list[str]] = {}
    for lp in lamps:
        by.setdefault(lamp_model(lp), []).append(f"'{lp.name}'")
    parts = [f"{m} for {', '.join(by[m])}" for m in ("table", "Warn surrogate", "Warn")
             if m in by]
    return "; ".join(parts) if parts else "no lamps"


def surrogate_lamp(lamp: Lamp) -> Lamp:
    """``lamp`` with its table replaced by the fitted Warn lobe (I0 scaled like the table:
    ``intensity_cd`` / table peak), the surrogate's soft cone inside any configured cone."""
    t = lamp.photometry
    if t is None:
        return lamp
    s = fit_surrogate(t)
    cone, soft = lamp.cone, lamp.cone_soft
    if s.cone_deg is not None and (cone is None or math.radians(s.cone_deg) < cone):
        cone, soft = math.radians(s.cone_deg), math.radians(s.cone_soft_deg)
    return replace(lamp, photometry=None, intensity_cd=lamp.intensity_cd * s.i0_cd / t.peak_cd,
                   concentration=s.c, cone=cone, cone_soft=soft)


def choose_models(scene: Scene, tolerance: float | None) -> tuple[Scene, list[ModelChoice]]:
    """The scene with each photometric lamp's model chosen (see the module Notes) and why."""
    table_lamps = [lp for lp in scene.lamps if lp.photometry is not None]
    if not table_lamps:
        return scene, []
    choices: dict[str, ModelChoice] = {}
    warn: set[str] = {lp.name for lp in table_lamps if lp.photometry_model == "warn"}
    for lp in table_lamps:
        if lp.photometry_model == "warn":
            choices[lp.name] = ModelChoice(lp.name, "warn", "warn", None, "asked for")
        elif lp.photometry_model == "table":
            choices[lp.name] = ModelChoice(lp.name, "table", "table", None, "asked for")
    auto = [lp for lp in table_lamps if lp.photometry_model == "auto"]
    if auto:
        choices.update(_auto(scene, auto, tolerance, warn))
    lamps = tuple(surrogate_lamp(lp) if lp.name in warn else lp for lp in scene.lamps)
    return replace(scene, lamps=lamps), [choices[lp.name] for lp in table_lamps]


def _auto(scene: Scene, auto: list[Lamp], tolerance: float | None, warn: set[str],
          ) -> dict[str, ModelChoice]:
    if tolerance is None:
        return {lp.name: ModelChoice(lp.name, "auto", "table", None,
                                     "no tolerance given ([scene] tolerance or --tolerance)")
                for lp in auto}
    if not scene.targets:
        return {lp.name: ModelChoice(lp.name, "auto", "warn", 0.0, "no targets to miss")
                for lp in auto}
    from twin.direct import pack_lamps, target_arrays, unit_contributions

    pts, nrm = target_arrays(scene.targets)
    with_table = [replace(lp, photometry_model="table") for lp in scene.lamps]
    pack = pack_lamps(with_table)
    total = unit_contributions(pts, nrm, pack) @ pack.output  # (T,) [lx], all tables
    sur = pack_lamps([surrogate_lamp(lp) for lp in auto])
    tab = pack_lamps(auto)
    err = np.abs(unit_contributions(pts, nrm, sur) * sur.output
                 - unit_contributions(pts, nrm, tab) * tab.output)  # (T, A) [lx]
    lit = total > 0
    rel = np.where(lit[:, None], err / np.where(lit, total, 1.0)[:, None], 0.0)
    worst = rel.max(axis=0)
    used = np.zeros(len(pts))
    out = {}
    for k in np.argsort(worst, kind="stable"):
        lp = auto[k]
        if np.all(used + rel[:, k] <= tolerance):
            used += rel[:, k]
            warn.add(lp.name)
            out[lp.name] = ModelChoice(lp.name, "auto", "warn", float(worst[k]),
                                       f"Warn surrogate within the tolerance {tolerance:g} at "
                                       f"every target (worst {worst[k]:.2%} of a target's lux)")
        else:
            t = int(np.argmax(used + rel[:, k] - tolerance))
            out[lp.name] = ModelChoice(lp.name, "auto", "table", float(worst[k]),
                                       f"the Warn surrogate would be off by {rel[t, k]:.2%} at "
                                       f"target '{scene.targets[t].name}', more than the "
                                       f"tolerance {tolerance:g} allows")
    return out


def explain(choices: list[ModelChoice]) -> list[str]:
    """One line per photometric lamp: which model and why."""
    return [f"lamp '{c.lamp}': {c.model} model (photometry_model = \"{c.asked}\"): {c.why}"
            for c in choices]
