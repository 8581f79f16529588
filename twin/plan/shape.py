"""Beam shaping as a factor: a lamp's column = its unshaped light × cone × doors × flaps.

The cone, the barn doors and the flaps multiply a lamp's light by a factor that depends only
on where a probe lies in the lamp frame (Warn 1983), not on the rest of the model. So the
planner computes each movable lamp's light once without the shaping it may move
(:func:`lamp_view`, through :func:`twin.plan.matrix.lamp_columns`, which is where a fidelity
level such as occlusion would enter), and during the search only re-evaluates the factors and
their exact derivatives with respect to the knobs (:class:`ShapeStack`).

Notes
-----
With S(t) = 3t² − 2t³ on [0, 1] (clipped), S'(t) = 6t(1 − t):
cone (half-angle δ, edge w): S((δ − γ)/w); doors (limits lo, hi on a = atan2(x, z), edge w):
S((a − lo)/w) · S((hi − a)/w), and likewise on atan2(y, z); flaps the same on x, y, z [m].
Hard edges (w = 0) are indicators with zero derivative; the search therefore softens them.
These are exactly :func:`twin.lamp.cone_factor`, :func:`twin.lamp.door_factor` and
:func:`twin.lamp.flap_factor` (checked in tests/plan).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from twin import native
from twin.plan.matrix import Probes, contribution_matrix, lamp_columns
from twin.scene import Doors, Flaps, Lamp

#: the compiled shaping kernel (twin/_native/plan.c) or None for numpy (tests set it to None)
_C = native.load("plan")
#: knob slots of the compiled kernel: the cone, the door limits, the flap limits
SLOT = {("cone", 0): 0, **{("doors", i): 1 + i for i in range(4)},
        **{("flaps", i): 5 + i for i in range(6)}}


@dataclass(frozen=True)
class LampView:
    """The probes seen from one lamp: ``base`` (P,) [lx per unit output] without the shaping
    that may move; lamp-frame ``x, y, z`` (P,) [m]; ``gamma`` (P,) angle off the aim [rad];
    ``ax``, ``ay`` (P,) atan2(x, z), atan2(y, z) [rad]."""

    base: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    gamma: np.ndarray
    ax: np.ndarray
    ay: np.ndarray


def bare(lamp: Lamp, fields: set[str]) -> Lamp:
    """``lamp`` without the shaping ``fields`` ("cone", "doors", "flaps") the planner moves."""
    return replace(lamp, cone=None if "cone" in fields else lamp.cone,
                   cone_soft=0.0 if "cone" in fields else lamp.cone_soft,
                   doors=None if "doors" in fields else lamp.doors,
                   flaps=None if "flaps" in fields else lamp.flaps)


def lamp_view(lamp: Lamp, fields: set[str], probes: Probes, fidelity: str | None = None,
              base: np.ndarray | None = None) -> LampView:
    """The view of ``probes`` from ``lamp`` with the shaping ``fields`` ("cone", "doors",
    "flaps") taken out of its base light; ``base`` (P,) that light if already computed
    (:func:`lamp_views` computes it for many lamps in one kernel call)."""
    if base is None:
        base = lamp_columns([bare(lamp, fields)], probes, fidelity)[:, 0]
    d = probes.points - np.asarray(lamp.position, float)
    fr = lamp.frame()
    x, y, z = d @ fr[0], d @ fr[1], d @ fr[2]
    r = np.sqrt(x * x + y * y + z * z)
    gamma = np.arccos(np.clip(z / np.where(r > 0, r, 1.0), -1.0, 1.0))
    return LampView(base=base, x=x, y=y, z=z, gamma=gamma, ax=np.arctan2(x, z),
                    ay=np.arctan2(y, z))


def lamp_views(lamps: list[Lamp], fields: list[set[str]], probes: Probes,
               fidelity: str | None = None) -> list[LampView]:
    """:func:`lamp_view` of each lamp with its ``fields``, the base light of all of them
    from one call of the kernel."""
    base = contribution_matrix([bare(lp, f) for lp, f in zip(lamps, fields, strict=True)],
                               probes, fidelity)
    return [lamp_view(lp, f, probes, base=base[:, j])
            for j, (lp, f) in enumerate(zip(lamps, fields, strict=True))]


def _s(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S(t) and S'(t) of the clipped smoothstep."""
    tc = np.clip(t, 0.0, 1.0)
    return tc * tc * (3.0 - 2.0 * tc), 6.0 * tc * (1.0 - tc)


def _window(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """inside(v, lo, hi, w) (P, m) and its derivatives with respect to lo and hi, per column
    (lo, hi, w of shape (m,)); w = 0 is a hard window with zero derivatives, infinite limits
    never cut."""
    soft = w > 0.0
    ws = np.where(soft, w, 1.0)
    with np.errstate(invalid="ignore"):
        a, da = _s((v - lo) / ws)
        b, db = _s((hi - v) / ws)
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    a, da = np.where(fin_lo, a, 1.0), np.where(fin_lo, da, 0.0)
    b, db = np.where(fin_hi, b, 1.0), np.where(fin_hi, db, 0.0)
    hard = ((v >= lo) & (v <= hi)).astype(float)
    f = np.where(soft, a * b, hard)
    return f, np.where(soft, -da / ws * b, 0.0), np.where(soft, a * db / ws, 0.0)


class ShapeStack:
    """The movable lamps' views side by side, so that their columns and the derivatives with
    respect to every knob come from a few array operations.

    ``items``: (lamp, knobs, view) per movable lamp; knobs carry ``field`` and ``index``.
    """

    def __init__(self, items: list[tuple[Lamp, list, LampView]]) -> None:
        self.m = len(items)

        def st(name: str) -> np.ndarray:
            return np.stack([getattr(v, name) for _, _, v in items], axis=1)

        self.base, self.gamma = st("base"), st("gamma")
        self.ax, self.ay, self.x, self.y, self.z = st("ax"), st("ay"), st("x"), st("y"), st("z")
        lamps = [lp for lp, _, _ in items]
        fields = [{k.field for k in ks} for _, ks, _ in items]
        self.has = {f: np.array([f in fs for fs in fields]) for f in ("cone", "doors", "flaps")}
        self.cone0 = np.array([lp.cone if lp.cone is not None else np.pi for lp in lamps])
        self.cone_soft = np.array([lp.cone_soft for lp in lamps])
        self.doors0 = np.array([(lp.doors or Doors()).limits() for lp in lamps]).reshape(-1, 4)
        self.door_soft = np.array([lp.doors.soft if lp.doors else 0.0 for lp in lamps])
        self.flaps0 = np.array([(lp.flaps or Flaps()).limits() for lp in lamps]).reshape(-1, 6)
        self.flap_soft = np.array([lp.flaps.soft_m if lp.flaps else 0.0 for lp in lamps])
        #: per knob (in the order of the items' knobs): column, field, index
        self.knobs = [(j, k.field, k.index) for j, (_, ks, _) in enumerate(items) for k in ks]
        self.knob_lamp = np.array([j for j, _, _ in self.knobs], float)
        self.knob_slot = np.array([SLOT[(f, i)] for _, f, i in self.knobs], float)
        #: (7, m, P) base, gamma, ax, ay, x, y, z lamp by lamp, for the compiled kernel
        self.views = np.ascontiguousarray(np.stack(
            [a.T for a in (self.base, self.gamma, self.ax, self.ay, self.x, self.y, self.z)]))
        self._cone = [k for k, (_, f, _) in enumerate(self.knobs) if f == "cone"]
        self._door = [k for k, (_, f, _) in enumerate(self.knobs) if f == "doors"]
        self._flap = [k for k, (_, f, _) in enumerate(self.knobs) if f == "flaps"]

    def limits(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cone (m,) [rad], doors (m, 4) [rad] and flaps (m, 6) [m] at knob values ``theta``."""
        cone, doors, flaps = self.cone0.copy(), self.doors0.copy(), self.flaps0.copy()
        j = self.knob_lamp.astype(int)
        cone[j[self._cone]] = theta[self._cone]
        doors[j[self._door], [self.knobs[k][2] for k in self._door]] = theta[self._door]
        flaps[j[self._flap], [self.knobs[k][2] for k in self._flap]] = theta[self._flap]
        return cone, doors, flaps

    def params(self, theta: np.ndarray, soften: float) -> np.ndarray:
        """The compiled kernel's rows (m, 18): has cone/doors/flaps, δ, the cone's edge width
        before and after the cap at δ, door and flap widths, door and flap limits."""
        cone, doors, flaps = self.limits(theta)
        w0 = np.maximum(self.cone_soft, soften)
        dw = np.where(self.has["doors"], np.maximum(self.door_soft, soften), 0.0)
        return np.ascontiguousarray(np.column_stack([
            self.has["cone"], self.has["doors"], self.has["flaps"], cone, w0,
            np.minimum(w0, cone), dw, self.flap_soft, doors, flaps]), np.float64)

    def columns(self, theta: np.ndarray, soften: float, grad: bool = True,
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """As :meth:`__call__` (the numpy reference), from the compiled kernel when built."""
        if _C is None:
            return self(theta, soften, grad)
        n_p, k = self.base.shape[0], len(self.knobs)
        col = np.empty((self.m, n_p))
        out = np.empty((k, n_p)) if grad else np.empty((0, n_p))
        _C.shape(self.views, self.params(theta, soften), self.knob_lamp, self.knob_slot,
                 col, out, self.m, n_p, k if grad else 0)
        return col.T, (out.T if grad else None)

    def __call__(self, theta: np.ndarray, soften: float, grad: bool = True,
                 ) -> tuple[np.ndarray, np.ndarray | None]:
        """Columns (P, m) at knob values ``theta`` (K,), and with ``grad`` their derivative
        (P, K) with respect to each knob (each knob moves one column). The numpy reference
        path of :meth:`columns`."""
        factors, derivs = self._factors(theta, soften)
        col = self.base * np.ones(self.m)
        for f in factors.values():
            col = col * f
        if not grad:
            return col, None
        group = {("cone", 0): "cone"}
        for i in range(4):
            group[("doors", i)] = f"d{i // 2}"
        for i in range(6):
            group[("flaps", i)] = f"f{i // 2}"
        others: dict[str, np.ndarray] = {}
        for name in factors:
            o = self.base.copy()
            for other, f in factors.items():
                if other != name:
                    o *= f
            others[name] = o
        out = np.empty((self.base.shape[0], len(self.knobs)))
        for k, (j, f, i) in enumerate(self.knobs):
            g = group[(f, i)]
            out[:, k] = others[g][:, j] * derivs[(f, i)][:, j]
        return col, out

    def _factors(self, theta: np.ndarray, soften: float,
                 ) -> tuple[dict[str, np.ndarray], dict[tuple[str, int], np.ndarray]]:
        """The shaping factors (P, m) by group ("cone", "d0", "d1", "f0", "f1", "f2") and the
        derivative (P, m) of each knob's own factor by (field, index)."""
        cone, doors, flaps = self.cone0.copy(), self.doors0.copy(), self.flaps0.copy()
        for (j, f, i), v in zip(self.knobs, theta, strict=True):
            if f == "cone":
                cone[j] = v
            elif f == "doors":
                doors[j, i] = v
            else:
                flaps[j, i] = v
        factors: dict[str, np.ndarray] = {}
        derivs: dict[tuple[str, int], np.ndarray] = {}
        if self.has["cone"].any():
            w0 = np.maximum(self.cone_soft, soften)
            w = np.minimum(w0, cone)
            ws = np.where(w > 0, w, 1.0)
            s, ds = _s((cone - self.gamma) / ws)
            dt = 1.0 / ws - np.where(w0 > cone, (cone - self.gamma) / ws**2, 0.0)
            hard = (self.gamma <= cone).astype(float)
            live = self.has["cone"]
            factors["cone"] = np.where(live, np.where(w > 0, s, hard), 1.0)
            derivs[("cone", 0)] = np.where(live & (w > 0), ds * dt, 0.0)
        if self.has["doors"].any():
            w = np.where(self.has["doors"], np.maximum(self.door_soft, soften), 0.0)
            for axis, v in ((0, self.ax), (1, self.ay)):
                lo = np.where(self.has["doors"], doors[:, 2 * axis], -np.inf)
                hi = np.where(self.has["doors"], doors[:, 2 * axis + 1], np.inf)
                f, dlo, dhi = _window(v, lo, hi, w)
                factors[f"d{axis}"] = f
                derivs[("doors", 2 * axis)], derivs[("doors", 2 * axis + 1)] = dlo, dhi
        if self.has["flaps"].any():
            w = self.flap_soft
            for axis, v in ((0, self.x), (1, self.y), (2, self.z)):
                lo = np.where(self.has["flaps"], flaps[:, 2 * axis], -np.inf)
                hi = np.where(self.has["flaps"], flaps[:, 2 * axis + 1], np.inf)
                f, dlo, dhi = _window(v, lo, hi, w)
                factors[f"f{axis}"] = f
                derivs[("flaps", 2 * axis)], derivs[("flaps", 2 * axis + 1)] = dlo, dhi
        return factors, derivs
