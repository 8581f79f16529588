"""Calibration of the twin from illuminance readings: per-lamp gain, dimmer exponent and aim
error, and the ambient illuminance, by robust weighted least squares.

Pure functions on :class:`twin.scene.Scene` and the readings (pure data); no file I/O.

Notes
-----
A reading m is what a meter shows at a place p_m (position, normal) with the rig in a state
s_m (each lamp's level, cone, doors, flaps). The model of it is

    E_m = A + Σ_l g_l · o_l(λ_ml)^γ_l · U_l(p_m; s_ml, a_l)

with A the ambient illuminance [lx], g_l the lamp's gain on its output [1], o_l the
config's dimmer curve at the reading's level λ_ml, γ_l a correction of the curve's exponent
[1], and U_l the illuminance per unit output [lx] of the lamp in its state s_ml with its aim
tilted by the small angles a_l = (a_x, a_y) toward its own +x and +y (the lamp frame of
docs/config.md; the doors turn with the lamp). Nominal values: g = 1, γ = 1, a = 0, A the
config's ``ambient_lux``.

Residuals are weighted by the meter: r_m = (E_m − M_m)/σ_m with σ_m = u_m · max(M_m, 1 lx)
(u_m the relative standard uncertainty, 1σ). The fit is ``scipy.optimize.least_squares``
(trust-region reflective, bounds g ≥ 0, A ≥ 0, 0.2 ≤ γ ≤ 5, |a| ≤ 15°) with the soft-ℓ1
loss (scale 2.5σ), started from the linear non-negative solution for the gains and the
ambient (``lsq_linear``). Readings whose |r| exceeds :data:`OUTLIER_SIGMA` there are
reported as outliers and left out; the parameters are then refitted with the plain
quadratic loss, and their covariance is (JᵀJ)⁻¹ · max(1, χ²/ν) (ν = readings − parameters),
J the weighted Jacobian at the answer (Gauss–Newton; Seber & Wild, *Nonlinear Regression*,
§2.1). ∂E/∂g and ∂E/∂γ are analytic; ∂E/∂a by central differences of U.

A parameter the readings cannot determine stays at its nominal value, with the reason:
a lamp never lit at a measured place (gain), read at fewer than two non-zero levels below
full (dimmer), whose measured places do not spread across its beam in both directions
(aim), or whose value the readings fix only loosely (standard deviation above
:data:`STD_LIMIT`; named with the parameter it is most correlated with).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from twin.direct import pack_lamps, unit_contributions
from twin.scene import Lamp, LampSetting, Scene, Vec3
from twin.vec import lamp_frame, unit

#: parameter names per lamp, and the ambient's
LAMP_PARAMS = ("gain", "dimmer_exponent", "aim_x_deg", "aim_y_deg")
AMBIENT = "ambient_lux"
NOMINAL = {"gain": 1.0, "dimmer_exponent": 1.0, "aim_x_deg": 0.0, "aim_y_deg": 0.0}
BOUNDS = {"gain": (0.0, np.inf), "dimmer_exponent": (0.2, 5.0), "aim_x_deg": (-15.0, 15.0),
          "aim_y_deg": (-15.0, 15.0), AMBIENT: (0.0, np.inf)}
#: a parameter whose standard deviation exceeds this is not determined by the readings
STD_LIMIT = {"gain": 0.2, "dimmer_exponent": 0.2, "aim_x_deg": 2.0, "aim_y_deg": 2.0,
             AMBIENT: 25.0}
#: which loose parameter is given up first
DROP_ORDER = ("aim_x_deg", "aim_y_deg", "dimmer_exponent", "gain", AMBIENT)
#: a normalised residual |r| above this (in standard deviations) marks an outlier
OUTLIER_SIGMA = 4.0
#: scale of the robust (soft-ℓ1) loss, in standard deviations
ROBUST_SCALE = 2.5
#: σ floor: a reading of less than this is weighted as if it were this [lx]
LUX_FLOOR = 1.0
#: a gain below this (and within 3σ of 0) is a lamp that gives no measurable light
DEAD_GAIN = 0.05
#: aim derivative step [°]
AIM_STEP_DEG = 1e-3


@dataclass(frozen=True)
class Measurement:
    """One meter value: ``reading`` (index of the rig state it was taken in), ``place`` (a
    target name or "point N"), ``position`` [m], unit ``normal``, ``lux`` [lx] measured,
    ``uncertainty`` relative standard uncertainty (1σ) [1]."""

    reading: int
    place: str
    position: Vec3
    normal: Vec3
    lux: float
    uncertainty: float


@dataclass(frozen=True)
class Readings:
    """What was measured: ``states`` the rig settings of each reading (lamp name →
    LampSetting; lamps not named keep the scene's state) and every ``measurements`` value."""

    states: tuple[Mapping[str, LampSetting], ...]
    measurements: tuple[Measurement, ...]


@dataclass(frozen=True)
class Parameter:
    """One calibration parameter: ``lamp`` (None for the ambient), ``name``, ``value``,
    ``std`` (NaN when not fitted), ``nominal``, ``fitted``, and ``reason`` it was not."""

    lamp: str | None
    name: str
    value: float
    std: float
    nominal: float
    fitted: bool
    reason: str = ""


@dataclass(frozen=True)
class Residual:
    """A reading against the calibrated model: measured and predicted [lx], the
    normalised residual (predicted − measured)/σ [1], and whether it was an outlier."""

    reading: int
    place: str
    measured: float
    predicted: float
    normalised: float
    outlier: bool


@dataclass(frozen=True)
class CalibrationFit:
    """The fit, like scipy's OptimizeResult: ``success``, ``status`` (0 fitted, 1 nothing
    could be fitted, 2 the solver failed), ``message``, ``parameters``, ``residuals``,
    ``outliers`` (sentences), ``chi2`` and ``dof`` of the inliers, ``nfev``, ``time`` [s]."""

    success: bool
    status: int
    message: str
    parameters: tuple[Parameter, ...]
    residuals: tuple[Residual, ...]
    outliers: tuple[str, ...]
    chi2: float
    dof: int
    nfev: int
    time: float
    covariance: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))

    def value(self, lamp: str | None, name: str) -> float:
        for p in self.parameters:
            if p.lamp == lamp and p.name == name:
                return p.value
        raise KeyError((lamp, name))


# -- applying parameters to a scene ----------------------------------------------------------
def tilted_aim(lamp: Lamp, ax_deg: float, ay_deg: float) -> Vec3:
    """The lamp's aim turned by ``ax_deg`` toward its own +x and ``ay_deg`` toward +y [°]:
    unit(z + tan(a_x) x + tan(a_y) y) in the lamp frame (x, y, z)."""
    if ax_deg == 0.0 and ay_deg == 0.0:
        return lamp.aim
    f = _frame(lamp.aim, lamp.up)
    d = f[2] + math.tan(math.radians(ax_deg)) * f[0] + math.tan(math.radians(ay_deg)) * f[1]
    return tuple(float(v) for v in unit(d))  # type: ignore[return-value]


@lru_cache(maxsize=1024)
def _frame(aim: Vec3, up: Vec3) -> np.ndarray:
    return lamp_frame(np.asarray(aim, float), np.asarray(up, float))


def calibrated_lamp(lamp: Lamp, values: Mapping[str, float]) -> Lamp:
    """``lamp`` with a gain, a dimmer-exponent correction and an aim tilt [°] applied
    (missing names: nominal)."""
    g = values.get("gain", 1.0)
    gamma = values.get("dimmer_exponent", 1.0)
    aim = tilted_aim(lamp, values.get("aim_x_deg", 0.0), values.get("aim_y_deg", 0.0))
    return replace(lamp, intensity_cd=lamp.intensity_cd * g, aim=aim,
                   dimmer=replace(lamp.dimmer, exponent=lamp.dimmer.exponent * gamma))


def calibrated_scene(scene: Scene, parameters: tuple[Parameter, ...] | list[Parameter]
                     ) -> Scene:
    """``scene`` with every parameter's value applied (lamps by name; the ambient's
    luminance replaced, its colour kept)."""
    per: dict[str, dict[str, float]] = {}
    ambient = scene.ambient_lux
    for p in parameters:
        if p.lamp is None:
            ambient = p.value
        else:
            per.setdefault(p.lamp, {})[p.name] = p.value
    lamps = tuple(calibrated_lamp(lp, per[lp.name]) if lp.name in per else lp
                  for lp in scene.lamps)
    return replace(scene, lamps=lamps, ambient_lux=float(ambient))


# -- the model --------------------------------------------------------------------------------
def _state_key(lamp: Lamp) -> tuple:
    return (lamp.cone, lamp.flaps, lamp.doors)


class Design:
    """The readings against a scene: nominal outputs O (N, L) [1] and, per lamp, the places
    it lights grouped by its beam-shaping state, so U can be recomputed for a new aim."""

    def __init__(self, scene: Scene, readings: Readings) -> None:
        self.scene = scene
        self.lamps = scene.lamps
        ms = readings.measurements
        self.n, self.n_l = len(ms), len(scene.lamps)
        self.pts = np.array([m.position for m in ms], float).reshape(self.n, 3)
        self.nrm = unit(np.array([m.normal for m in ms], float).reshape(self.n, 3))
        self.lux = np.array([m.lux for m in ms], float)
        self.places = [(m.reading, m.place) for m in ms]
        self.sigma = np.array([m.uncertainty for m in ms], float) * np.maximum(self.lux,
                                                                               LUX_FLOOR)
        states = [scene.with_settings(dict(s)) for s in readings.states]
        rows = np.array([m.reading for m in ms], int)
        # per state, not per reading: the outputs and the beam-shaping key of every lamp
        out_k = np.array([[lp.output for lp in st.lamps] for st in states]).reshape(
            len(states), self.n_l)
        self.O = out_k[rows] if self.n else np.zeros((0, self.n_l))
        self.levels = np.array([[lp.level for lp in st.lamps] for st in states]).reshape(
            len(states), self.n_l)[rows] if self.n else np.zeros((0, self.n_l))
        #: per lamp: list of (row indices, lamp state) groups where its output is > 0
        self.groups: list[list[tuple[np.ndarray, Lamp]]] = []
        for li in range(self.n_l):
            by_key: dict[tuple, tuple[list[int], Lamp]] = {}
            for k, st in enumerate(states):
                if out_k[k, li] > 0:
                    lamp = st.lamps[li]
                    by_key.setdefault(_state_key(lamp), ([], lamp))[0].append(k)
            self.groups.append([(np.flatnonzero(np.isin(rows, ks)), lp)
                                for ks, lp in by_key.values()])
        with np.errstate(divide="ignore"):
            self.logO = np.where(self.O > 0, np.log(np.where(self.O > 0, self.O, 1.0)), 0.0)
        cols = self.columns({li: [(0.0, 0.0)] for li in range(self.n_l)})
        self.U0 = np.column_stack([cols[li][:, 0] for li in range(self.n_l)]) \
            if self.n_l else np.zeros((self.n, 0))

    def unit_column(self, li: int, ax: float, ay: float) -> np.ndarray:
        """U_l [lx per unit output] at every reading (0 where the lamp is off), aim tilted
        by (ax, ay) [°]."""
        return self.unit_columns(li, [(ax, ay)])[:, 0]

    def columns(self, wanted: dict[int, list[tuple[float, float]]]
                ) -> dict[int, np.ndarray]:
        """:meth:`unit_columns` for several lamps at once: every (lamp, state, aim) variant in
        one pack and one kernel call over all readings (each kept on its own rows)."""
        variants, where = [], []
        for li, aims in wanted.items():
            for g, (_rows, lamp) in enumerate(self.groups[li]):
                for a, (ax, ay) in enumerate(aims):
                    variants.append(replace(lamp, aim=tilted_aim(lamp, ax, ay)))
                    where.append((li, g, a))
        out = {li: np.zeros((self.n, len(aims))) for li, aims in wanted.items()}
        if not variants:
            return out
        rows = np.unique(np.concatenate([self.groups[li][g][0] for li, g, _ in where]))
        block = unit_contributions(self.pts[rows], self.nrm[rows], pack_lamps(variants))
        pos = np.full(self.n, -1)
        pos[rows] = np.arange(len(rows))
        for v, (li, g, a) in enumerate(where):
            ix = self.groups[li][g][0]
            out[li][ix, a] = block[pos[ix], v]
        return out

    def unit_columns(self, li: int, aims: list[tuple[float, float]]) -> np.ndarray:
        """(N, k): :meth:`unit_column` for each of k aim tilts [°], in one kernel call per
        beam-shaping state."""
        out = np.zeros((self.n, len(aims)))
        for ix, lamp in self.groups[li]:
            variants = [replace(lamp, aim=tilted_aim(lamp, ax, ay)) for ax, ay in aims]
            out[ix] = unit_contributions(self.pts[ix], self.nrm[ix], pack_lamps(variants))
        return out


class Model:
    """The free parameters of a fit over a :class:`Design`: packs and unpacks the vector,
    evaluates the weighted residuals and their Jacobian."""

    def __init__(self, design: Design, free: list[tuple[int | None, str]],
                 fixed: dict[tuple[int | None, str], float]) -> None:
        self.d, self.free = design, free
        self.values = dict(fixed)
        self.aim_lamps = sorted({li for li, n in free if n.startswith("aim")})
        self._cache: dict[int, tuple] = {}
        self._dcache: dict[int, tuple] = {}

    def set(self, x: np.ndarray) -> None:
        for k, v in zip(self.free, x, strict=True):
            self.values[k] = float(v)

    def get(self, li: int | None, name: str) -> float:
        return self.values.get((li, name), NOMINAL.get(name, 0.0))

    def _aims(self) -> tuple:
        return tuple((li, self.get(li, "aim_x_deg"), self.get(li, "aim_y_deg"))
                     for li in self.aim_lamps)

    def U(self, li: int) -> np.ndarray:
        ax, ay = self.get(li, "aim_x_deg"), self.get(li, "aim_y_deg")
        if ax == 0.0 and ay == 0.0:
            return self.d.U0[:, li]
        key = self._aims()
        hit = self._cache.get(0)
        if hit is None or hit[0] != key:  # every tilted lamp in one kernel call
            cols = self.d.columns({a[0]: [(a[1], a[2])] for a in key
                                   if (a[1], a[2]) != (0.0, 0.0)})
            hit = (key, {k: v[:, 0] for k, v in cols.items()})
            self._cache[0] = hit
        return hit[1][li]

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gains g (L,), exponents γ (L,), O^γ (N, L) and U (N, L) at the current values."""
        d = self.d
        g = np.array([self.get(li, "gain") for li in range(d.n_l)])
        gamma = np.array([self.get(li, "dimmer_exponent") for li in range(d.n_l)])
        with np.errstate(divide="ignore", invalid="ignore"):
            opow = np.where(d.O > 0, np.power(np.where(d.O > 0, d.O, 1.0), gamma), 0.0)
        U = d.U0.copy()
        for li in self.aim_lamps:
            U[:, li] = self.U(li)
        return g, gamma, opow, U

    def terms(self) -> np.ndarray:
        """(N, L) each lamp's illuminance [lx] at every reading."""
        g, _, opow, U = self._arrays()
        return g * opow * U

    def predicted(self, x: np.ndarray | None = None) -> np.ndarray:
        if x is not None:
            self.set(x)
        return self.get(None, AMBIENT) + self.terms().sum(axis=1)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return (self.predicted(x) - self.d.lux) / self.d.sigma

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        self.set(x)
        d = self.d
        g, _, opow, U = self._arrays()
        J = np.zeros((d.n, len(self.free)))
        for j, (li, name) in enumerate(self.free):
            if li is None:
                J[:, j] = 1.0
            elif name == "gain":
                J[:, j] = opow[:, li] * U[:, li]
            elif name == "dimmer_exponent":
                J[:, j] = g[li] * opow[:, li] * d.logO[:, li] * U[:, li]
            else:
                J[:, j] = g[li] * opow[:, li] * self._aim_derivative(li, name)
        return J / d.sigma[:, None]

    def _aim_derivative(self, li: int, name: str) -> np.ndarray:
        """∂U_l/∂a [lx per unit output per °] by central differences, both angles of the
        lamp from one kernel call (cached for the current aim)."""
        key = self._aims()
        hit = self._dcache.get(0)
        if hit is None or hit[0] != key:  # every aim lamp's four variants in one call
            h = AIM_STEP_DEG
            cols = self.d.columns({a[0]: [(a[1] + h, a[2]), (a[1] - h, a[2]), (a[1], a[2] + h),
                                          (a[1], a[2] - h)] for a in key})
            hit = (key, {k: ((c[:, 0] - c[:, 1]) / (2 * h), (c[:, 2] - c[:, 3]) / (2 * h))
                         for k, c in cols.items()})
            self._dcache[0] = hit
        return hit[1][li][0] if name == "aim_x_deg" else hit[1][li][1]


# -- which parameters the readings can determine -----------------------------------------------
def _beam_half_width(lamp: Lamp) -> float | None:
    """Half-angle [°] of the lamp's beam: the 50 % angle of cos^c, narrowed by a cone;
    None for a lamp with no beam (c = 0, no cone, no doors)."""
    c = lamp.concentration
    w = math.degrees(math.acos(0.5 ** (1.0 / c))) if c > 0 else 90.0
    if lamp.cone is not None:
        w = min(w, math.degrees(lamp.cone))
    if c == 0 and lamp.cone is None and lamp.doors is None and lamp.flaps is None:
        return None
    return w


def _aim_spread(design: Design, li: int) -> tuple[float, float]:
    """The spread [°] of the lit places' directions in the lamp frame, across x and y."""
    lamp = design.lamps[li]
    lit = np.flatnonzero((design.O[:, li] > 0) & (design.U0[:, li] > 0))
    if len(lit) == 0:
        return 0.0, 0.0
    f = lamp.frame()
    v = design.pts[lit] - np.asarray(lamp.position, float)
    x, y, z = v @ f[0], v @ f[1], v @ f[2]
    ax, ay = np.degrees(np.arctan2(x, z)), np.degrees(np.arctan2(y, z))
    return float(np.ptp(ax)), float(np.ptp(ay))


def candidates(design: Design) -> tuple[list[tuple[int | None, str]], dict[tuple, str]]:
    """The parameters the readings can touch, and a reason for each one they cannot."""
    free: list[tuple[int | None, str]] = []
    why: dict[tuple, str] = {}
    for li, lamp in enumerate(design.lamps):
        lit = (design.O[:, li] > 0) & (design.U0[:, li] > 0)
        if not lit.any():
            for n in LAMP_PARAMS:
                why[(li, n)] = "never on at a measured place (off, or no place in its light)"
            continue
        free.append((li, "gain"))
        lv = np.unique(np.round(design.O[lit, li], 6))
        if len(lv[(lv > 0) & (lv < 1)]) >= 1 and len(lv[lv > 0]) >= 2:
            free.append((li, "dimmer_exponent"))
        else:
            why[(li, "dimmer_exponent")] = ("read at fewer than two non-zero levels "
                                            "(needs one below full)")
        width = _beam_half_width(lamp)
        sx, sy = _aim_spread(design, li)
        for n, s in (("aim_x_deg", sx), ("aim_y_deg", sy)):
            if width is None:
                why[(li, n)] = "has no beam to aim (concentration 0, no cone or doors)"
            elif s < 0.5 * width:
                axis = n[4]
                why[(li, n)] = (f"its readings do not sample its beam across its width in "
                                f"{axis} (places span {s:.1f}°, needs {0.5 * width:.1f}°)")
            else:
                free.append((li, n))
    free.append((None, AMBIENT))
    return free, why


def _label(design: Design, key: tuple[int | None, str]) -> str:
    li, name = key
    return name if li is None else f"{name} of '{design.lamps[li].name}'"


def _dependent(design: Design, J: np.ndarray, free: list) -> dict[tuple, str]:
    """Parameters whose Jacobian column lies (numerically) in the span of the others."""
    from scipy.linalg import qr

    norms = np.linalg.norm(J, axis=0)
    out: dict[tuple, str] = {}
    ok = norms > 0
    for j in np.flatnonzero(~ok):
        out[free[j]] = "no reading depends on it"
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return out
    Jn = J[:, idx] / norms[idx]
    _, R, piv = qr(Jn, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    for k in range(len(idx)):
        if k >= len(diag) or diag[k] < 1e-8:
            j = idx[piv[k]]
            corr = np.abs(Jn.T @ Jn[:, piv[k]])
            corr[piv[k]] = -1
            other = free[idx[int(np.argmax(corr))]]
            out[free[j]] = f"confounded with {_label(design, other)}"
    return out


# -- the fit ------------------------------------------------------------------------------------
def fit(scene: Scene, readings: Readings, *, outlier_sigma: float = OUTLIER_SIGMA,
        max_rounds: int = 12) -> CalibrationFit:
    """Calibrate ``scene`` to ``readings`` (see the module Notes): the parameters the
    readings determine, their standard deviations, a residual per reading and the
    outliers left out. The small dense algebra runs on one BLAS thread (twin/blas.py:
    on a busy machine OpenBLAS's hand-offs cost more than the arithmetic)."""
    from twin.blas import one_blas_thread

    with one_blas_thread():
        return _fit(scene, readings, outlier_sigma, max_rounds)


def _fit(scene: Scene, readings: Readings, outlier_sigma: float, max_rounds: int
         ) -> CalibrationFit:
    t0 = time.perf_counter()
    d = Design(scene, readings)
    if d.n == 0:
        return _result(d, None, {}, np.ones(0, bool), np.zeros((0, 0)), 1,
                       "no readings: nothing to calibrate", 0, t0)
    free, why = candidates(d)
    values = _linear_start(d, free, scene.ambient_lux)
    mask = np.ones(d.n, bool)
    nfev, cov, status, message = 0, np.zeros((0, 0)), 0, ""
    for _ in range(max_rounds):
        model = Model(d, free, values)
        x0 = np.array([_clip(k[1], values.get(k, _nominal(scene, k))) for k in free])
        lost = _dependent(d, model.jacobian(x0)[mask], free)
        if lost:
            why.update(lost)
            free = [k for k in free if k not in lost]
            continue
        x, n_ev, ok, msg = _solve(model, x0, mask, outlier_sigma)
        nfev += n_ev
        mask = np.abs(model.residuals(x)) <= outlier_sigma if ok else mask
        x, n_ev, ok, msg = _solve(model, x, mask, None)
        nfev += n_ev
        values.update(zip(free, x, strict=True))
        if not ok:
            status, message = 2, f"the solver failed: {msg}"
            break
        cov = _covariance(model, x, mask)
        drop = _dead_lamp_params(d, free, values, cov) or _loose(d, free, values, cov)
        if not drop:
            break
        why.update(drop)
        free = [k for k in free if k not in drop]
        for k in drop:
            values.pop(k, None)
    final = Model(d, free, values)
    if status == 0 and free:
        cov = _covariance(final, np.array([values[k] for k in free]), mask)
    return _result(d, final, why, mask, cov, status, message, nfev, t0)


def _nominal(scene: Scene, key: tuple[int | None, str]) -> float:
    return scene.ambient_lux if key[0] is None else NOMINAL[key[1]]


def _clip(name: str, v: float) -> float:
    lo, hi = BOUNDS[name]
    return float(min(max(v, lo), hi))


def _linear_start(d: Design, free: list, ambient: float) -> dict[tuple, float]:
    """Gains and ambient from the linear, non-negative weighted least squares at the nominal
    dimmer curves and aims (``lsq_linear``): the start of the non-linear fit."""
    cols = [k for k in free if k[1] in ("gain", AMBIENT)]
    A = np.column_stack([d.O[:, k[0]] * d.U0[:, k[0]] if k[0] is not None else np.ones(d.n)
                         for k in cols]) / d.sigma[:, None]
    res = lsq_linear(A, d.lux / d.sigma, bounds=(0.0, np.inf), method="bvls")
    out = {k: float(v) for k, v in zip(cols, res.x, strict=True)}
    if (None, AMBIENT) not in out:
        out[(None, AMBIENT)] = ambient
    return out


def _solve(model: Model, x0: np.ndarray, mask: np.ndarray, robust: float | None
           ) -> tuple[np.ndarray, int, bool, str]:
    """One least_squares run over the readings in ``mask``: the soft-ℓ1 loss when
    ``robust`` (outlier detection), else plain least squares."""
    lo = np.array([BOUNDS[k[1]][0] for k in model.free])
    hi = np.array([BOUNDS[k[1]][1] for k in model.free])
    w = mask.astype(float)

    def fun(x: np.ndarray) -> np.ndarray:
        return model.residuals(x) * w

    def jac(x: np.ndarray) -> np.ndarray:
        return model.jacobian(x) * w[:, None]

    if not len(x0):
        return x0, 0, True, "nothing free"
    res = least_squares(fun, np.clip(x0, lo, hi), jac=jac, bounds=(lo, hi), method="trf",
                        loss="soft_l1" if robust else "linear", f_scale=ROBUST_SCALE,
                        x_scale="jac", max_nfev=200)
    return res.x, int(res.nfev), res.status > 0, str(res.message)


def _covariance(model: Model, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ · max(1, χ²/ν) over the inliers (a pseudo-inverse by SVD)."""
    J = model.jacobian(x)[mask]
    r = model.residuals(x)[mask]
    dof = max(int(mask.sum()) - len(x), 1)
    s2 = max(1.0, float(r @ r) / dof)
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    keep = s > s[0] * 1e-12 if len(s) else s > 0
    inv = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    return inv * s2


def _dead_lamp_params(d: Design, free: list, values: dict, cov: np.ndarray
                      ) -> dict[tuple, str]:
    """A lamp whose gain is below :data:`DEAD_GAIN` and indistinguishable from 0 (within
    3σ) shows neither its dimmer curve nor its aim."""
    out = {}
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for j, (li, name) in enumerate(free):
        g = values[(li, name)] if li is not None else 1.0
        if li is None or name != "gain" or g >= DEAD_GAIN or g > max(3 * std[j], 1e-3):
            continue
        for k in free:
            if k[0] == li and k[1] != "gain":
                out[k] = (f"'{d.lamps[li].name}' gives no measurable light (gain "
                          f"{values[(li, name)]:.2g} ± {std[j]:.1g}): nothing shows its "
                          + ("dimmer curve" if k[1] == "dimmer_exponent" else "aim"))
    return out


def _loose(d: Design, free: list, values: dict, cov: np.ndarray) -> dict[tuple, str]:
    """The parameter determined most loosely beyond its :data:`STD_LIMIT`, if any, with the
    parameter it is most correlated with."""
    if not len(free):
        return {}
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    limit = np.array([max(STD_LIMIT[n], 0.25 * abs(values.get((li, n), 0.0)))
                      if li is None else STD_LIMIT[n] for li, n in free])
    ratio = std / limit
    if not np.any(ratio > 1.0):
        return {}
    # an aim goes first, then a dimmer exponent, the gain last: the gain is what every rig
    # gets wrong, and a loose aim or exponent lets the gain wander with it
    rank = np.array([DROP_ORDER.index(n) for _, n in free]) - 10.0 * (ratio > 1.0)
    j = int(np.lexsort((-ratio, rank))[0])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[j] / (std[j] * std)
    corr[j] = 0.0
    corr = np.nan_to_num(corr)
    k = int(np.argmax(np.abs(corr))) if len(free) > 1 else j
    unit_ = " lx" if free[j][0] is None else ("°" if free[j][1].startswith("aim") else "")
    text = f"the readings fix it only to ±{std[j]:.3g}{unit_}"
    if k != j and abs(corr[k]) > 0.5:
        text += f" (confounded with {_label(d, free[k])}, correlation {corr[k]:+.2f})"
    return {free[j]: text}


def _result(d: Design, model: Model | None, why: dict, mask: np.ndarray, cov: np.ndarray,
            status: int, message: str, nfev: int, t0: float) -> CalibrationFit:
    free = model.free if model is not None else []
    std = np.sqrt(np.maximum(np.diag(cov), 0.0)) if len(free) and cov.size else \
        np.full(len(free), np.nan)
    params = []
    keys = [(li, n) for li in range(d.n_l) for n in LAMP_PARAMS] + [(None, AMBIENT)]
    for key in keys:
        li, name = key
        nominal = _nominal(d.scene, key)
        if key in free:
            j = free.index(key)
            params.append(Parameter(None if li is None else d.lamps[li].name, name,
                                    float(model.values[key]), float(std[j]), nominal, True))
        else:
            params.append(Parameter(None if li is None else d.lamps[li].name, name, nominal,
                                    math.nan, nominal, False, why.get(key, "not fitted")))
    pred = model.predicted() if model is not None else np.full(d.n, d.scene.ambient_lux)
    z = (pred - d.lux) / np.where(d.sigma > 0, d.sigma, 1.0)
    ms = list(enumerate(d.places))
    residuals = tuple(Residual(m[0], m[1], float(d.lux[i]), float(pred[i]), float(z[i]),
                               bool(not mask[i])) for i, m in ms)
    outliers = tuple(f"reading #{r.reading + 1} at '{r.place}': measured {r.measured:.4g} lx, the "
                     f"calibrated twin predicts {r.predicted:.4g} lx ({r.normalised:+.1f}σ): "
                     "left out" for r in residuals if r.outlier)
    n_in = int(mask.sum())
    chi2 = float(np.sum(z[mask] ** 2))
    dof = n_in - len(free)
    if status == 0 and not free:
        status, message = 1, message or "no parameter can be determined from these readings"
    if status == 0:
        message = (f"fitted {len(free)} of {len(keys)} parameters to {n_in} readings"
                   + (f" ({len(outliers)} outliers left out)" if outliers else "")
                   + (f"; chi2/dof = {chi2 / dof:.2f}" if dof > 0 else ""))
    return CalibrationFit(success=status == 0, status=status, message=message,
                          parameters=tuple(params), residuals=residuals, outliers=outliers,
                          chi2=chi2, dof=dof, nfev=nfev, time=time.perf_counter() - t0,
                          covariance=cov)
