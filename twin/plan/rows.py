"""The brief as linear rows in the lamp outputs: r(o) = C (A o + E_amb) + D o − d.

Each row is dimensionless (a relative error, already multiplied by √weight) and has a kind:
``EQ`` (want r = 0), ``GE`` (want r ≥ 0) or ``LE`` (want r ≤ 0), and is hard or soft.
The planner minimises Σ_soft φ(r)² with φ(r) = r for EQ, min(r, 0) for GE and max(r, 0) for LE,
subject to the hard rows. Every wish, including ratio and uniformity, is linear in o:

    lux wish          (E_t − lux) / lux                     EQ
    band              (E_t − lux_min) / lux_min  GE,  (E_t − lux_max) / lux_max  LE
    ratio a : b = r   (E_a − r E_b) / E_ref                 EQ
    uniformity U0     (E_i − U0 · mean_g E) / E_ref  GE  for every i of the group g
    spill             (E_i − lux_max) / lux_max  LE
    budget            (Σ w_l o_l − B) / B  LE
    least change      √λ (o_l − o_l⁰)  EQ ;  a tiny ridge √δ o_l keeps the minimiser unique
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import sparse

from twin.plan.brief import Band, Brief, LuxWish, Ratio, Spill, Uniformity
from twin.plan.matrix import Probes
from twin.scene import Scene
from twin.vec import unit

EQ, GE, LE = 0, 1, -1
#: owners of rows that are not wishes
BUDGET_OUTPUT, BUDGET_POWER, CHANGE, RIDGE = -1, -2, -3, -4
#: weight δ of the tie-breaking ridge (relative to a unit relative error)
RIDGE_WEIGHT = 1e-10
#: illuminance below which a wished value is not used as a relative scale [lx]
LUX_FLOOR = 1.0


@dataclass(frozen=True)
class Rows:
    """``C`` (R, P) sparse, ``D`` (R, L), ``d`` (R,), ``kind`` (R,) EQ/GE/LE, ``hard`` (R,),
    ``owner`` (R,) index into the brief's wishes (or a negative code above)."""

    C: sparse.csr_matrix
    D: np.ndarray
    d: np.ndarray
    kind: np.ndarray
    hard: np.ndarray
    owner: np.ndarray

    @cached_property
    def CT(self) -> sparse.csr_matrix:
        """Cᵀ (P, R), made once (the search's gradient applies it at every evaluation)."""
        return self.C.T.tocsr()

    def system(self, A: np.ndarray, ambient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M (R, L) and d_eff (R,) with r = M o − d_eff for the probe matrix ``A``."""
        return self.C @ A + self.D, self.d - self.C @ ambient


def wished_targets(brief: Brief) -> list[tuple[str, str]]:
    """Every (target, measure) the brief looks at, in first-mention order."""
    keys: dict[tuple[str, str], None] = {}  # insertion-ordered set
    for w in brief.wishes:
        names = (w.a, w.b) if isinstance(w, Ratio) else (
            w.targets if isinstance(w, Uniformity | Spill) else (w.target,))
        for n in names:
            keys.setdefault((n, w.measure))
    return list(keys)


def make_probes(scene: Scene, brief: Brief) -> Probes:
    """The probes (target, measure) of ``brief`` in ``scene``; KeyError for unknown targets."""
    by_name = {t.name: t for t in scene.targets}
    keys = wished_targets(brief)
    missing = sorted({n for n, _ in keys if n not in by_name})
    if missing:
        raise KeyError(f"the brief names unknown targets: {', '.join(missing)}")
    n = len(keys)
    pts = np.array([by_name[k].position for k, _ in keys], float).reshape(n, 3)
    nrm = unit(np.array([by_name[k].normal for k, _ in keys], float).reshape(n, 3))
    cyl = np.array([m == "cylindrical" for _, m in keys], bool)
    return Probes(points=pts, normals=nrm, cylindrical=cyl,
                  ambient=np.full(n, float(scene.ambient_lux)), keys=tuple(keys))


def reference_lux(brief: Brief) -> float:
    """A typical wished illuminance [lx]: the median lux wish (100 lx without any)."""
    vals = [w.lux for w in brief.wishes if isinstance(w, LuxWish) and w.lux > 0]
    vals += [v for w in brief.wishes if isinstance(w, Band)
             for v in (w.lux_min, w.lux_max) if v]
    return float(np.median(vals)) if vals else 100.0


class _RowBuilder:
    """Rows collected one by one: sparse C entries, right-hand sides, kinds, hardness,
    owners and D rows (L,)."""

    def __init__(self, n_lamps: int) -> None:
        self.n_l = n_lamps
        self.ci: list[int] = []
        self.cj: list[int] = []
        self.cv: list[float] = []
        self.d: list[float] = []
        self.kind: list[int] = []
        self.hard: list[bool] = []
        self.owner: list[int] = []
        self.drows: dict[int, np.ndarray] = {}  # the rows with lamp terms, by row number

    def row(self, entries: list[tuple[int, float]], rhs: float, kind: int, hard: bool,
            owner: int, drow: np.ndarray | None = None) -> None:
        r = len(self.d)
        for j, v in entries:
            self.ci.append(r)
            self.cj.append(j)
            self.cv.append(v)
        self.d.append(rhs)
        self.kind.append(kind)
        self.hard.append(hard)
        self.owner.append(owner)
        if drow is not None:
            self.drows[r] = drow

    def build(self, n_probes: int) -> Rows:
        n_r = len(self.d)
        C = sparse.csr_matrix((self.cv, (self.ci, self.cj)), shape=(n_r, n_probes))
        D = np.zeros((n_r, self.n_l))
        for r, drow in self.drows.items():
            D[r] = drow
        return Rows(C=C, D=D,
                    d=np.array(self.d, float), kind=np.array(self.kind, int),
                    hard=np.array(self.hard, bool), owner=np.array(self.owner, int))


def build_rows(scene: Scene, brief: Brief, probes: Probes, outputs0: np.ndarray,
               moving: np.ndarray, watts: np.ndarray) -> Rows:
    """Rows of ``brief``; ``outputs0`` (L,) current outputs, ``moving`` (L,) bool lamps whose
    level may change, ``watts`` (L,) [W] at full output."""
    b = _RowBuilder(len(scene.lamps))
    _wish_rows(b, brief, probes)
    _budget_rows(b, brief, moving, watts)
    _change_rows(b, brief, outputs0, moving)
    return b.build(probes.n)


def _wish_rows(b: _RowBuilder, brief: Brief, probes: Probes) -> None:
    """The rows of every wish, in the brief's order (see the module's table)."""
    ref = reference_lux(brief)
    lux_of = {w.target: w.lux for w in brief.wishes if isinstance(w, LuxWish)}
    for k, w in enumerate(brief.wishes):
        sw = float(np.sqrt(w.weight))
        if isinstance(w, LuxWish):
            s = max(w.lux, LUX_FLOOR)
            b.row([(probes.index(w.target, w.measure), sw / s)], sw * w.lux / s, EQ, w.hard, k)
        elif isinstance(w, Band):
            p = probes.index(w.target, w.measure)
            for lux, kind in ((w.lux_min, GE), (w.lux_max, LE)):
                if lux is not None:
                    s = max(lux, LUX_FLOOR)
                    b.row([(p, sw / s)], sw * lux / s, kind, w.hard, k)
        elif isinstance(w, Ratio):
            s = max(lux_of.get(w.a) or w.ratio * (lux_of.get(w.b) or 0.0) or ref, LUX_FLOOR)
            pa, pb = probes.index(w.a, w.measure), probes.index(w.b, w.measure)
            b.row([(pa, sw / s), (pb, -w.ratio * sw / s)], 0.0, EQ, w.hard, k)
        elif isinstance(w, Uniformity):
            idx = [probes.index(t, w.measure) for t in w.targets]
            wl = [lux_of[t] for t in w.targets if lux_of.get(t)]
            s = max(float(np.mean(wl)) if wl else ref, LUX_FLOOR)
            g = len(idx)
            for i in idx:
                ent = {j: -w.u0 / g for j in idx}
                ent[i] += 1.0
                b.row([(j, sw * v / s) for j, v in ent.items()], 0.0, GE, w.hard, k)
        elif isinstance(w, Spill):
            s = max(w.lux_max, LUX_FLOOR)
            for t in w.targets:
                b.row([(probes.index(t, w.measure), sw / s)], sw * w.lux_max / s, LE, w.hard,
                      k)
        else:  # pragma: no cover - the brief's types are closed
            raise TypeError(f"unknown wish {w!r}")


def _budget_rows(b: _RowBuilder, brief: Brief, moving: np.ndarray, watts: np.ndarray) -> None:
    """The output and power budgets (hard LE rows on the lamps whose level may change)."""
    bud = brief.budget
    if bud.max_output is not None:
        s = max(bud.max_output, 1e-6)
        b.row([], bud.max_output / s, LE, True, BUDGET_OUTPUT, moving.astype(float) / s)
    if bud.max_power_w is not None:
        s = max(bud.max_power_w, 1e-6)
        b.row([], bud.max_power_w / s, LE, True, BUDGET_POWER,
              np.where(moving, watts, 0.0) / s)


def _change_rows(b: _RowBuilder, brief: Brief, outputs0: np.ndarray, moving: np.ndarray,
                 ) -> None:
    """Least change from the current outputs, and the tie-breaking ridge, per moving lamp."""
    lam = np.sqrt(brief.least_change) if brief.least_change > 0 else 0.0
    for j in np.flatnonzero(moving):
        e = np.zeros(b.n_l)
        if lam > 0:
            e[j] = lam
            b.row([], lam * outputs0[j], EQ, False, CHANGE, e.copy())
        e[j] = np.sqrt(RIDGE_WEIGHT)
        b.row([], 0.0, EQ, False, RIDGE, e)
