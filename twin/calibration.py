"""Calibration of the twin from illuminance readings: per-lamp gain, dimmer exponent and aim
error, and the ambient illuminance, by robust weighted least squares.

Pure functions on :class:`twin.scene.Scene` and the readings (pure data); no file I/O.

Notes
-----
A reading m is what a meter shows at a place p_m (position, normal) with the rig in a state
s_m (each lamp's level, cone, doors, flaps). The model of it is

    E_m = A + Σ_l g_l · o_l(λ_ml)^γ_l · V_l(p_m) · U_l(p_m; s_ml, a_l)

with A the ambient illuminance [lx], g_l the lamp's gain on its output [1], o_l the
config's dimmer curve at the reading's level λ_ml, γ_l a correction of the curve's exponent
[1], and U_l the illuminance per unit output [lx] of the lamp in its state s_ml with its aim
tilted by the small angles a_l = (a_x, a_y) toward its own +x and +y (the lamp frame of
docs/config.md; the doors turn with the lamp). V_l(p_m) [1] is the lamp's visibility from
the place under a set at the set's fidelity — the predictor's (:mod:`twin.shadows`, hard
rays to the lamp's centre; :mod:`twin.sampling`, the disc's visible fraction at "soft";
through gels, weighted by the lamp's colour), 1 without a set or at "direct" — computed
once per place and lamp (:func:`twin.calmodel.reading_visibility`). A place in every
lamp's shadow reads the ambient alone. Nominal values: g = 1, γ = 1, a = 0, A the config's
``ambient_lux``.

Residuals are weighted by the meter: r_m = (E_m − M_m)/σ_m with σ_m = u_m · max(Ê_m, 1 lx)
(u_m the relative standard uncertainty, 1σ; Ê_m the measured value M_m while outliers are
sought, then the model's prediction at the robust stage's answer for the final refit, see
:func:`_reweighted`), combined in quadrature with the model's own
sampling error at the soft level, √(Σ_l (o_l U_l σ_V,l)²) (σ_V the disc estimate's
standard error). The fit is ``scipy.optimize.least_squares``
(trust-region reflective, bounds g ≥ 0, A ≥ 0, 0.2 ≤ γ ≤ 5, |a| ≤ 15°) with the soft-ℓ1
loss (scale 2.5σ), started from the linear non-negative solution for the gains and the
ambient (``lsq_linear``). Readings whose |r| exceeds :data:`OUTLIER_SIGMA` there are
reported as outliers and left out; the parameters are then refitted with the plain
quadratic loss, and their covariance is (JᵀJ)⁻¹ · max(1, χ²/ν) (ν = readings − parameters),
J the weighted Jacobian at the answer (Gauss–Newton; Seber & Wild, *Nonlinear Regression*,
§2.1). ∂E/∂g and ∂E/∂γ are analytic; ∂E/∂a by central differences of U.

A photometric lamp's U is its table's light (:mod:`twin.photometry`) turned with the aim,
so ∂E/∂a is the central difference of the table's intensity (and of an IES tilt factor)
between the two tilted aims, which the kernel evaluates like any aim; its beam width
for the aim's spread test is half its table's narrower 50 % angle.

A parameter the readings cannot determine stays at its nominal value, with the reason:
a lamp never lit at a measured place (gain), read at fewer than two non-zero levels below
full (dimmer), whose measured places do not spread across its beam in both directions
(aim), or whose value the readings fix only loosely (standard deviation above
:data:`STD_LIMIT`; named with the parameter it is most correlated with).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.calmodel import (
    AMBIENT,
    LAMP_PARAMS,
    NOMINAL,
    Design,
    Measurement,
    Model,
    Parameter,
    Readings,
    calibrated_lamp,
    calibrated_scene,
    tilted_aim,
)
from twin.scene import Lamp, Scene
from twin.wording import count

__all__ = ["AMBIENT", "LAMP_PARAMS", "NOMINAL", "CalibrationFit", "Design", "Measurement",
           "Model", "Parameter", "Readings", "Residual", "calibrated_lamp", "calibrated_scene",
           "candidates", "fit", "tilted_aim"]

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
#: least_squares' ftol and xtol: a step below 1e-5 of the parameters' norm is far below
#: their standard deviations, and each evaluation costs the aim derivatives (one fewer per
#: solve on the 24-lamp benchmark: about 15 % of the fit)
SOLVER_TOL = 1e-5
#: a gain below this (and within 3σ of 0) is a lamp that gives no measurable light
DEAD_GAIN = 0.05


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


# -- which parameters the readings can determine -----------------------------------------------
def _beam_half_width(lamp: Lamp) -> float | None:
    """Half-angle [°] of the lamp's beam: the 50 % angle of cos^c (of a photometric lamp:
    half its table's narrower beam angle, C0–C180 or C90–C270), narrowed by a cone; None
    for a lamp with no beam (c = 0 or a table without a beam, no cone, no doors)."""
    if lamp.photometry is not None:
        from twin.photometry.surrogate import table_beam_field

        beams = [b for b, _ in table_beam_field(lamp.photometry).values() if b == b]
        w = 0.5 * min(beams) if beams else 90.0  # a plane with no 50 % beam does not narrow it
        flat = w >= 90.0
    else:
        c = lamp.concentration
        w = math.degrees(math.acos(0.5 ** (1.0 / c))) if c > 0 else 90.0
        flat = c == 0
    if lamp.cone is not None:
        w = min(w, math.degrees(lamp.cone))
    if flat and lamp.cone is None and lamp.doors is None and lamp.flaps is None:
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
def fit(scene: Scene, readings: Readings, *, geometry: Any = None,
        outlier_sigma: float = OUTLIER_SIGMA, max_rounds: int = 12) -> CalibrationFit:
    """Calibrate ``scene`` to ``readings`` (see the module Notes): the parameters the
    readings determine, their standard deviations, a residual per reading and the
    outliers left out. ``geometry`` the set (:class:`twin.fidelity.SetGeometry`, e.g. a
    config's ``geometry``): at its fidelity each lamp's light at each place is scaled by
    the lamp's visibility there (shadows, gels; None: no set, direct light only). The
    small dense algebra runs on one BLAS thread (twin/blas.py: on a busy machine
    OpenBLAS's hand-offs cost more than the arithmetic)."""
    from twin.blas import one_blas_thread

    with one_blas_thread():
        return _fit(scene, readings, geometry, outlier_sigma, max_rounds)


def _fit(scene: Scene, readings: Readings, geometry: Any, outlier_sigma: float,
         max_rounds: int) -> CalibrationFit:
    t0 = time.perf_counter()
    d = Design(scene, readings, geometry)
    if d.n == 0:
        return _result(d, None, {}, np.ones(0, bool), np.zeros((0, 0)), 1,
                       "no readings: nothing to calibrate", 0, t0)
    free, why = candidates(d)
    values = _linear_start(d, free, scene.ambient_lux)
    mask = np.ones(d.n, bool)
    nfev, cov, status, message, held = 0, np.zeros((0, 0)), 0, "", 0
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
        if ok:
            mask, held = _inliers(model.residuals(x), mask, outlier_sigma, len(free))
        x, n_ev, ok, msg = _reweighted(model, x, mask) if ok else (x, 0, ok, msg)
        nfev += n_ev
        values.update(zip(free, x, strict=True))
        if not ok:
            status, message = 2, f"the solver failed: {msg}"
            break
        cov = _covariance(model, x, mask)
        # the outliers left out may leave too few readings for some parameter: re-check
        drop = _dependent(d, model.jacobian(x)[mask], free) or \
            _dead_lamp_params(d, free, values, cov) or _loose(d, free, values, cov)
        if not drop:
            break
        why.update(drop)
        free = [k for k in free if k not in drop]
        for k in drop:
            values.pop(k, None)
    final = Model(d, free, values)
    if status == 0 and free:
        cov = _covariance(final, np.array([values[k] for k in free]), mask)
    return _result(d, final, why, mask, cov, status, message, nfev, t0, held)


def _inliers(r: np.ndarray, mask: np.ndarray, sigma: float, n_free: int
             ) -> tuple[np.ndarray, int]:
    """The readings kept after the robust stage's normalised residuals ``r`` [1], and how
    many readings beyond ``sigma`` had to be kept all the same.

    A reading can be shown wrong only by others that the model, fitted without it, still
    has to satisfy: after leaving the outliers out at least one reading more than there are
    parameters must remain (ν ≥ 1). Otherwise the readings cannot tell which of them is
    wrong — two readings at one state that disagree, with one reading to spare, would have
    the robust loss keep either and call the other the outlier, and the fit then put its
    parameters through the one kept with error bars from the meter alone (a dimmer exponent
    of 2.4 ± 0.06, truth 1). So none is left out: the plain fit over all of them scales the
    covariance by χ²/ν, and the message says the readings disagree."""
    out = mask & (np.abs(r) > sigma)
    if not out.any() or int((mask & ~out).sum()) >= n_free + 1:
        return mask & ~out, 0
    return mask, int(out.sum())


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
    from scipy.optimize import lsq_linear  # here, not at import: scipy.optimize costs ~0.3 s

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
    from scipy.optimize import least_squares

    res = least_squares(fun, np.clip(x0, lo, hi), jac=jac, bounds=(lo, hi), method="trf",
                        loss="soft_l1" if robust else "linear", f_scale=ROBUST_SCALE,
                        x_scale="jac", max_nfev=200, ftol=SOLVER_TOL, xtol=SOLVER_TOL)
    return res.x, int(res.nfev), res.status > 0, str(res.message)


def _reweighted(model: Model, x: np.ndarray, mask: np.ndarray
                ) -> tuple[np.ndarray, int, bool, str]:
    """Plain least squares over the inliers with each reading's σ from the model's
    prediction at ``x`` (the robust stage's answer), not from the reading itself.

    A σ from the measured value weights the readings that came out low more and pulls the
    parameters down, by about u² in relative terms: over 50 draws of 400 class-C readings
    (tests/calibration/test_shadows.py) the ambient came out 2.1σ and a gain 1.3σ low on
    average, and 2σ covered the ambient half the time. Weights from a prediction depend on
    the noise only through the whole fit, so the weighted normal equations keep a zero mean
    (quasi-likelihood); weights a little off cost efficiency only at second order, so one
    refit is enough (iterating it to convergence changed nothing measurable there, at twice
    the time). Both biases are then below 0.1σ."""
    model.d.weigh(model.predicted(x))
    return _solve(model, x, mask, None)


def _covariance(model: Model, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ · max(1, χ²/ν) over the inliers (a pseudo-inverse by SVD), plus what the
    meters' systematic errors do to the answer (:func:`_systematic`)."""
    J = model.jacobian(x)[mask]
    r = model.residuals(x)[mask]
    dof = max(int(mask.sum()) - len(x), 1)
    s2 = max(1.0, float(r @ r) / dof)
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    keep = s > s[0] * 1e-12 if len(s) else s > 0
    inv = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    return inv * s2 + _systematic(model.d, J, inv, mask)


def _systematic(d: Design, J: np.ndarray, inv: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Covariance of the answer from the meters' calibration errors: a meter k that reads
    (1 + b_k) times the light, b_k ~ N(0, s_k²) shared by all its readings, moves the
    answer by G d_k b_k, with G = (JᵀJ)⁻¹ Jᵀ diag(1/σ) the least-squares answer's
    sensitivity to the readings and d_k the meter's readings (0 elsewhere) [lx]; so
    Σ_k s_k² (G d_k)(G d_k)ᵀ (first order; one handheld meter scales every gain and the
    ambient by its factor, and leaves exponents and aims where they are)."""
    n = J.shape[1]
    sys_ = d.systematic[mask]
    out = np.zeros((n, n))
    if not np.any(sys_ > 0):
        return out
    G = inv @ J.T / d.sigma[mask][None, :]
    meters = np.array(d.meter, dtype=object)[mask]
    for k in set(meters[sys_ > 0]):
        sel = (meters == k) & (sys_ > 0)
        v = G[:, sel] @ d.lux[mask][sel]
        out += float(np.max(sys_[sel])) ** 2 * np.outer(v, v)
    return out


def _redundancy_note(held: int, n_in: int, n_free: int) -> str:
    """What the message adds when the readings could not check one another."""
    if held:
        some = f"{held} reading disagrees" if held == 1 else f"{held} readings disagree"
        return (f"; {some} with the fit by more than "
                f"{OUTLIER_SIGMA:g}σ, but {count(n_in, 'reading')} for "
                f"{count(n_free, 'parameter')} cannot show "
                "which is wrong: none was left out, and the error bars are widened by "
                "chi2/dof (take more readings)")
    if n_in == n_free and n_free:
        return (f"; {count(n_in, 'reading')} for {count(n_free, 'parameter')}: no reading "
                "checks another, "
                "so a wrong one would go unseen (take more readings)")
    return ""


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
            status: int, message: str, nfev: int, t0: float, held: int = 0
            ) -> CalibrationFit:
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
        message = (f"fitted {len(free)} of {count(len(keys), 'parameter')} to "
                   f"{count(n_in, 'reading')}"
                   + (f" ({count(len(outliers), 'outlier')} left out)" if outliers else "")
                   + (f"; chi2/dof = {chi2 / dof:.2f}" if dof > 0 else "")
                   + _redundancy_note(held, n_in, len(free)))
    return CalibrationFit(success=status == 0, status=status, message=message,
                          parameters=tuple(params), residuals=residuals, outliers=outliers,
                          chi2=chi2, dof=dof, nfev=nfev, time=time.perf_counter() - t0,
                          covariance=cov)
