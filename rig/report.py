"""Formatting of predictions and plans for people (tables) and programs (JSON)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from rig.settings import settings_to_json
from twin.direct import luminance
from twin.prediction import Prediction
from twin.scene import Lamp, Scene
from twin.wording import count

if TYPE_CHECKING:
    from twin.plan import PlanResult, WishOutcome

#: a lamp is listed as contributing when it gives at least this share of a target's lux
SHARE_SHOWN = 0.01


def rounded(x: float, digits: int = 4) -> float:
    """Round for display/JSON to ``digits`` significant figures (0 stays 0)."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return x
    return round(x, digits - 1 - int(math.floor(math.log10(abs(x)))))


def contributions(pred: Prediction, i: int) -> list[tuple[str, float]]:
    """(lamp, lux) of the lamps that give a target at least SHARE_SHOWN of its light."""
    row = pred.per_lamp[i]
    total = pred.lux[i]
    order = np.argsort(-row, kind="stable")
    return [(pred.lamp_names[j], float(row[j])) for j in order
            if total > 0 and row[j] >= SHARE_SHOWN * total]


def prediction_json(pred: Prediction, scene: Scene) -> dict[str, Any]:
    targets = []
    for i, t in enumerate(scene.targets):
        d: dict[str, Any] = {
            "name": t.name,
            "lux": rounded(pred.lux[i], 6),
            "rgb": [rounded(v, 6) for v in pred.rgb[i]],
            "lux_err": rounded(pred.lux_err[i], 3),
            **_err_parts(pred, i),
            "wish": t.lux,
            "contributions": {n: rounded(v, 6) for n, v in contributions(pred, i)},
        }
        if t.viewer is not None:
            d["luminance_cd_m2"] = [rounded(v, 6) for v in pred.luminance[i]]
        targets.append(d)
    out = {"targets": targets, "ambient_lux": pred.ambient_lux, "fidelity": pred.fidelity}
    if hasattr(pred, "explanation"):  # twin.fidelity.FidelityPrediction
        out["explanation"] = list(pred.explanation)
        out["choices"] = dict(pred.choices)
    return out


def _err_parts(pred: Prediction, i: int) -> dict[str, float]:
    """``lux_err``'s two parts where the prediction has them (twin.fidelity): the standard
    error of the sampled parts and the bound on the bounce light not gathered."""
    stat = getattr(pred, "lux_err_stat", None)
    trunc = getattr(pred, "lux_err_truncation", None)
    if stat is None or trunc is None:
        return {}
    return {"lux_err_stat": rounded(stat[i], 3), "lux_err_truncation": rounded(trunc[i], 3)}


def table(headers: list[str], rows: list[list[str]], align: str | None = None) -> str:
    """A plain-text table; ``align`` a string of 'l'/'r' per column."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(headers)]
    align = align or "l" + "r" * (len(headers) - 1)

    def fmt(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) if a == "l" else c.rjust(w)
                         for c, w, a in zip(cells, widths, align, strict=True)).rstrip()

    lines = [fmt(headers), fmt(["-" * w for w in widths])]
    lines += [fmt(r) for r in rows]
    return "\n".join(lines)


def lux_text(x: float) -> str:
    return f"{x:,.1f}" if abs(x) < 1e7 else f"{x:.4g}"


def prediction_table(pred: Prediction, scene: Scene) -> str:
    has_view = any(t.viewer is not None for t in scene.targets)
    has_err = bool(np.any(pred.lux_err > 0))
    headers = ["target", "lux"] + (["± lux"] if has_err else []) + ["wish", "R:G:B"]
    headers += (["luminance cd/m²"] if has_view else []) + ["lamps (lux)"]
    rows = []
    for i, t in enumerate(scene.targets):
        rgb = pred.rgb[i]
        m = max(float(rgb.max()), 1e-300)
        row = [t.name, lux_text(pred.lux[i])]
        if has_err:
            row.append(lux_text(pred.lux_err[i]))
        row += ["-" if t.lux is None else lux_text(t.lux),
                ":".join(f"{v / m:.2f}" for v in rgb) if rgb.max() > 0 else "-"]
        if has_view:
            row.append("-" if t.viewer is None else f"{float(luminance(pred.luminance[i])):,.1f}")
        contrib = contributions(pred, i)
        row.append(", ".join(f"{n} {lux_text(v)}" for n, v in contrib) or "-")
        rows.append(row)
    align = "l" + "r" * (len(headers) - 2) + "l"
    foot = f"ambient {lux_text(pred.ambient_lux)} lx included; fidelity: {pred.fidelity}"
    return table(headers, rows, align) + "\n" + foot


def lamp_setting_cells(lamp: Lamp, deg: str = "", metre: str = "", pct: str = "%",
                       ) -> list[str]:
    """A lamp's rig-changeable state as table cells: level [%], cone [°], doors [°] and
    flaps [m] (only the limits it has), with the unit suffixes given."""
    doors = "-" if lamp.doors is None else " ".join(
        f"{k}={math.degrees(v):.1f}{deg}" for k, v in zip(("x−", "x+", "y−", "y+"),
                                                           lamp.doors.limits(), strict=True)
        if abs(v) < math.pi) or "-"
    flaps = "-" if lamp.flaps is None else " ".join(
        f"{k}={v:.2f}{metre}" for k, v in zip(("x−", "x+", "y−", "y+", "z−", "z+"),
                                               lamp.flaps.limits(), strict=True)
        if math.isfinite(v)) or "-"
    cone = "-" if lamp.cone is None else f"{math.degrees(lamp.cone):.1f}{deg}"
    return [f"{100 * lamp.level:.1f}{pct}", cone, doors, flaps]


def plan_json(res: PlanResult, scene: Scene) -> dict[str, Any]:
    """The `rig plan --json` object: success, message, settings, targets (with wishes), and
    more, for the plan ``res`` of ``scene``."""
    pred = prediction_json(res.prediction, scene)
    by_target: dict[str, list[dict[str, Any]]] = {}
    wishes = []
    for o in res.wishes:
        d = {"kind": type(o.wish).__name__.lower(), "targets": list(o.targets),
             "wish": o.text, "measure": getattr(o.wish, "measure", "normal"),
             "predicted": rounded(o.predicted, 6), "error": rounded(o.error, 6), "met": o.met,
             "hard": bool(getattr(o.wish, "hard", False)), "unit": o.unit}
        wishes.append(d)
        for t in o.targets:
            by_target.setdefault(t, []).append(d)
    for t in pred["targets"]:
        t["wishes"] = by_target.get(t["name"], [])
    return {"success": res.success, "status": res.status, "message": res.message,
            "settings": settings_to_json(res.settings), "targets": pred["targets"],
            "wishes": wishes, "missed": list(res.missed), "binding": list(res.binding),
            "fun": res.fun, "nit": res.nit, "nfev": res.nfev, "time_s": round(res.time, 4),
            "ambient_lux": pred["ambient_lux"], "fidelity": res.fidelity}


def plan_table(res: PlanResult, scene: Scene) -> str:
    """The table `rig plan` prints: the lamps' settings, the wishes, the verdict."""
    rows = [[lp.name, *lamp_setting_cells(lp)]
            for lp in scene.with_settings(res.settings).lamps]
    out = [table(["lamp", "level", "cone °", "doors °", "flaps m"], rows, "lrrll")]
    err = wish_errors(res, scene)
    has_err = any(e is not None and e > 0 for e in err)
    wrows = []
    for o, e in zip(res.wishes, err, strict=True):
        fmt = lux_text if o.unit == "lx" else (lambda x: f"{x:.3f}")
        row = [wish_name(o), o.text + (" (hard)" if getattr(o.wish, "hard", False) else ""),
               fmt(o.predicted)]
        if has_err:
            row.append("-" if e is None else lux_text(e))
        wrows.append(row + ["0" if o.met else fmt(o.error), "yes" if o.met else "NO"])
    if wrows:
        head = ["target", "wish", "predicted", *(["± lux"] if has_err else []), "error", "met"]
        out.append(table(head, wrows, "llr" + "r" * has_err + "rl"))
    out.append(("plan: " if res.success else "plan FAILED: ") + res.message)
    if res.binding:
        out.append("binding: " + "; ".join(res.binding))
    out.append(f"{count(res.nit, 'iteration')}, {count(res.nfev, 'light evaluation')}, "
               f"{res.time:.2f} s; "
               f"ambient {lux_text(scene.ambient_lux)} lx included; fidelity: "
               f"{res.fidelity}")
    return "\n\n".join(out)


def wish_errors(res: PlanResult, scene: Scene) -> list[float | None]:
    """Per wish of ``res``, the ``lux_err`` [lx] of its prediction: that of its target for a
    wish on one target in lux (None for ratios and groups)."""
    index = {t.name: i for i, t in enumerate(scene.targets)}
    lux_err = res.prediction.lux_err
    return [float(lux_err[index[o.targets[0]]]) if o.unit == "lx" and len(o.targets) == 1
            and o.targets[0] in index else None for o in res.wishes]


def wish_name(o: WishOutcome) -> str:
    """How a wish is named in tables: its targets (or its own name for more than two), with
    "(cyl.)" for cylindrical illuminance."""
    name = " : ".join(o.targets) if len(o.targets) <= 2 else getattr(o.wish, "name", "")
    if getattr(o.wish, "measure", "normal") == "cylindrical":
        name += " (cyl.)"
    return name
