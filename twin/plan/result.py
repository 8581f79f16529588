"""The planner's answer, in the style of ``scipy.optimize.OptimizeResult``, and its verdicts.

A :class:`PlanResult` holds the settings to send (already snapped to the devices'
resolution), the prediction of what those settings really produce, one :class:`WishOutcome`
per wish, the wishes missed and the limits that bind, and the solver's bookkeeping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.plan.brief import Band, LuxWish, Ratio, Spill, Uniformity
from twin.prediction import Prediction
from twin.scene import LampSetting

#: absolute slack [lx] added to relative tolerances (dimmer steps near darkness)
ABS_TOL_LUX = 0.05

STATUS_MESSAGES = {
    0: "every wish is met",
    1: "the brief cannot be met in full: best compromise",
    2: "the limits (hard wishes) cannot all be met: best compromise",
    3: "nothing to plan: no wishes",
}


@dataclass(frozen=True)
class WishOutcome:
    """How one wish fares: ``text`` what was asked, ``predicted`` the achieved value (lx for
    lux wishes, bands and spill (the highest), ratio for ratios, Emin/Eavg for uniformity),
    ``wanted`` the nearest value that would meet it, ``error`` predicted − wanted (0 if met),
    ``met``, ``targets`` the targets it is about, ``unit`` "lx" or "1"."""

    wish: object
    text: str
    targets: tuple[str, ...]
    predicted: float
    wanted: float
    error: float
    met: bool
    unit: str

    def __post_init__(self) -> None:  # plain Python numbers (JSON-ready)
        for k in ("predicted", "wanted", "error"):
            object.__setattr__(self, k, float(getattr(self, k)))
        object.__setattr__(self, "met", bool(self.met))


@dataclass(frozen=True)
class PlanResult:
    """The plan.

    ``settings`` lamp name → LampSetting (snapped); ``prediction`` of the full scene at those
    settings (at ``fidelity``); ``outputs`` (L,) relative outputs [1]; ``wishes`` per-wish
    outcomes; ``residuals`` (R,) the rows' weighted relative errors at the answer;
    ``fun`` Σ soft φ² at the answer; ``success`` every wish met; ``status`` 0 met,
    1 soft wishes missed, 2 hard wishes missed, 3 nothing to plan; ``message``; ``missed`` and
    ``binding`` sentences; ``nit`` outer iterations, ``nfev`` light evaluations, ``time`` [s];
    ``fidelity`` the level planned and predicted at ("direct", "shadows", "soft").
    """

    settings: dict[str, LampSetting]
    prediction: Prediction
    outputs: np.ndarray
    wishes: tuple[WishOutcome, ...]
    residuals: np.ndarray
    fun: float
    success: bool
    status: int
    message: str
    missed: tuple[str, ...]
    binding: tuple[str, ...]
    nit: int
    nfev: int
    time: float
    fidelity: str = "direct"

    def __getitem__(self, key: str) -> object:  # scipy-style res["x"] access
        return getattr(self, key)


def lux_fmt(x: float) -> str:
    return f"{x:,.1f}" if abs(x) < 1e7 else f"{x:.4g}"


def _name(target: str, measure: str) -> str:
    return f"'{target}'" + (" (cylindrical)" if measure == "cylindrical" else "")


def outcome(w: object, value: dict[tuple[str, str], float], tol: float) -> WishOutcome:
    """Judge wish ``w`` given the achieved probe values ``value`` [lx]."""
    if isinstance(w, LuxWish):
        e = value[(w.target, w.measure)]
        ok = abs(e - w.lux) <= tol * w.lux + ABS_TOL_LUX
        return WishOutcome(w, f"{lux_fmt(w.lux)} lx", (w.target,), e, w.lux,
                           0.0 if ok else e - w.lux, ok, "lx")
    if isinstance(w, Band):
        e = value[(w.target, w.measure)]
        lo = -math.inf if w.lux_min is None else w.lux_min
        hi = math.inf if w.lux_max is None else w.lux_max
        near = min(max(e, lo), hi)
        ok = lo * (1 - tol) - ABS_TOL_LUX <= e <= hi * (1 + tol) + ABS_TOL_LUX
        text = (f"≤ {lux_fmt(hi)} lx" if w.lux_min is None else
                f"≥ {lux_fmt(lo)} lx" if w.lux_max is None else
                f"{lux_fmt(lo)}–{lux_fmt(hi)} lx")
        return WishOutcome(w, text, (w.target,), e, near, 0.0 if ok else e - near, ok, "lx")
    if isinstance(w, Ratio):
        ea, eb = value[(w.a, w.measure)], value[(w.b, w.measure)]
        q = ea / eb if eb > 0 else math.inf
        ok = math.isfinite(q) and abs(q - w.ratio) <= tol * w.ratio
        return WishOutcome(w, f"{w.ratio:g} : 1", (w.a, w.b), q, w.ratio,
                           0.0 if ok else q - w.ratio, ok, "1")
    if isinstance(w, Uniformity):
        es = np.array([value[(t, w.measure)] for t in w.targets])
        avg = float(es.mean())
        u = float(es.min()) / avg if avg > 0 else 0.0
        ok = u >= w.u0 * (1 - tol)
        return WishOutcome(w, f"U0 ≥ {w.u0:g}", w.targets, u, w.u0, 0.0 if ok else u - w.u0,
                           ok, "1")
    if isinstance(w, Spill):
        e = max(value[(t, w.measure)] for t in w.targets)
        ok = e <= w.lux_max * (1 + tol) + ABS_TOL_LUX
        return WishOutcome(w, f"≤ {lux_fmt(w.lux_max)} lx", w.targets, e, w.lux_max,
                           0.0 if ok else e - w.lux_max, ok, "lx")
    raise TypeError(f"unknown wish {w!r}")


def explain(o: WishOutcome, contrib: dict[str, dict[str, float]],
            at_max: dict[str, str | None], at_min: dict[str, str | None], ambient: float,
            ) -> tuple[str, list[str]]:
    """One sentence on a missed wish, and the limits that bind it.

    ``contrib`` target → {lamp: lux it can give there}; ``at_max``/``at_min`` lamp → how it
    sits at the top/bottom of its range ("at 100%", "fixed at 30%") or None."""
    w = o.wish
    if o.unit == "lx":
        t = o.targets[0] if len(o.targets) == 1 else None
        label = _name(t, w.measure) if t else f"'{w.name}'"
        short = o.error < 0
        amount = f"{lux_fmt(abs(o.error))} lux {'short' if short else 'over'}"
        lamps = [n for n, v in (contrib.get(t, {}) or {}).items() if v > 0] if t else []
        state = at_max if short else at_min
        lims = [n for n in lamps if state.get(n)]
        if not short and ambient > 0 and o.predicted <= ambient * (1 + 1e-9) + ABS_TOL_LUX:
            return (f"ambient {lux_fmt(ambient)} lx alone is {amount} on {label}",
                    [f"ambient {lux_fmt(ambient)} lx"])
        if short and t and not lamps:
            return f"no lamp reaches {label}: {amount}", []
        binds = [f"{n} {state[n]}" for n in lims]
        if lims and len(lims) == len(lamps):
            return f"{_grouped(lims, state)} still {amount} on {label}", binds
        also = f"; {_grouped(lims, state)}" if lims else ""
        return f"{amount} on {label} (traded against other wishes{also})", binds
    what = "ratio" if isinstance(w, Ratio) else "uniformity"
    names = " : ".join(f"'{t}'" for t in o.targets) if isinstance(w, Ratio) else f"'{w.name}'"
    return (f"{what} {names} reaches {o.predicted:.3g}, wished {o.text} "
            f"(traded against other wishes or limits)", [])


def _grouped(names: list[str], state: dict[str, str | None]) -> str:
    """"key, fill at 100%, back fixed at 30%": lamps in order, grouped by their state."""
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(str(state[n]), []).append(n)
    return ", ".join(f"{', '.join(ns)} {st}" for st, ns in groups.items())
