"""What a measured table says in a few numbers, and the Warn lamp closest to it.

:func:`beam_field` gives the beam (50 %) and field (10 %) angles of a table or a Warn lobe in
the C0–C180 and C90–C270 planes; :func:`fit_surrogate` fits I0 cos^c γ, with a soft-edged
cone where that lowers the error, and reports how far it is from the file.

Notes
-----
Beam and field angles (CIE 43 / IES practice): in each plane through the aim, the full angle
between the outermost directions on either side where the intensity is still ≥ 50 % (10 %)
of the table's maximum; none (NaN) in a plane that never reaches it, as the plane of an
asymmetric cyc light across its peak. Found on a 0.05° grid of the bilinear table.

The fit: the target is the mean over C of the table, Ī(γ), on a 0.25° grid of γ over 0–90°
(0–180° when the file emits backward). Model: I0 cos^c γ · S((δ − γ)/w) (S the smoothstep,
no cone: S = 1). For fixed (c, δ, w) the best I0 is linear least squares; (log c, δ, w) are
found by a bounded search from the c of the beam angle (c = ln 0.5 / ln cos(θ_b / 2)). The
cone is kept only if it lowers the RMS error by more than a tenth.

Errors reported, as percentages of the table's peak: RMS and maximum of I_surrogate − I_table
over all directions on a 2° C × 0.25° γ grid where either exceeds 1 % of the peak (so a
rotationally symmetric surrogate of an asymmetric fixture is judged on every plane, not on
the mean); the flux error (Φ_surrogate − Φ_table)/Φ_table; the surrogate's beam and field
angles against the file's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from twin.lamp import concentration_for_beam, cone_factor, warn_factor
from twin.photometry.table import PhotometricTable, relative_intensity

STEP_DEG = 0.05
PLANES = {"C0-C180": (0.0, 180.0), "C90-C270": (90.0, 270.0)}


@dataclass(frozen=True)
class Surrogate:
    """The Warn lamp fitted to a table: ``i0_cd`` [cd], ``c`` [1], ``cone_deg`` half-angle
    [°] or None, ``cone_soft_deg`` [°]; errors: ``rms_pct``, ``max_pct`` [% of peak],
    ``flux_err_pct`` [%]; ``beam_deg``/``field_deg`` per plane, the surrogate's
    (a Warn lobe is the same in every plane)."""

    i0_cd: float
    c: float
    cone_deg: float | None
    cone_soft_deg: float
    rms_pct: float
    max_pct: float
    flux_lm: float
    flux_err_pct: float
    beam_deg: float
    field_deg: float

    def relative(self, gamma: np.ndarray) -> np.ndarray:
        """I [cd] of the surrogate at angles ``gamma`` [rad] from the aim."""
        g = np.asarray(gamma, float)
        out = self.i0_cd * warn_factor(np.cos(g), self.c)
        if self.cone_deg is not None:
            out = out * cone_factor(np.cos(g), math.radians(self.cone_deg),
                                    math.radians(self.cone_soft_deg))
        return out


def plane_profile(t: PhotometricTable, c_deg: float, gamma: np.ndarray) -> np.ndarray:
    """I [cd] of the table in the half-plane C = ``c_deg`` [°] at ``gamma`` [rad] from the aim
    (lamp-frame directions, so Types B and A are read in the same planes)."""
    c = math.radians(c_deg)
    x, y, z = np.sin(gamma) * math.cos(c), np.sin(gamma) * math.sin(c), np.cos(gamma)
    return t.peak_cd * relative_intensity(t, x, y, z)


def _outer(gamma_deg: np.ndarray, prof: np.ndarray, level: float) -> float:
    """The largest γ [°] where ``prof`` ≥ ``level`` (NaN when nowhere)."""
    idx = np.flatnonzero(prof >= level)
    return float(gamma_deg[idx[-1]]) if len(idx) else math.nan


def _full_angle(pa: np.ndarray, pb: np.ndarray, g: np.ndarray, level: float) -> float:
    """The full angle [°] across the plane's two halves at ``level``: NaN when neither half
    reaches it (an asymmetric fixture's plane away from its peak), not a beam of 0°."""
    a, b = _outer(g, pa, level), _outer(g, pb, level)
    return math.nan if math.isnan(a) and math.isnan(b) else float(np.nansum([a, b]))


def beam_field(profile, peak: float) -> dict[str, tuple[float, float]]:
    """Beam and field angles [°] per plane: ``profile(c_deg, gamma_rad)`` → I [cd]; NaN in a
    plane where the intensity stays below 50 % (10 %) of ``peak`` [cd]."""
    g = np.arange(0.0, 180.0 + STEP_DEG / 2, STEP_DEG)
    out = {}
    for name, (a, b) in PLANES.items():
        pa, pb = profile(a, np.radians(g)), profile(b, np.radians(g))
        out[name] = (_full_angle(pa, pb, g, 0.5 * peak), _full_angle(pa, pb, g, 0.1 * peak))
    return out


def table_beam_field(t: PhotometricTable) -> dict[str, tuple[float, float]]:
    """Beam and field angles [°] of the table in the C0–C180 and C90–C270 planes."""
    return beam_field(lambda c, g: plane_profile(t, c, g), t.peak_cd)


def _fit_range(t: PhotometricTable) -> np.ndarray:
    back = not t.forward_only()
    return np.radians(np.arange(0.0, (180.0 if back else 90.0) + 1e-9, 0.25))


def _mean_profile(t: PhotometricTable, gamma: np.ndarray) -> np.ndarray:
    cs = np.arange(0.0, 360.0, 5.0)
    return np.mean([plane_profile(t, c, gamma) for c in cs], axis=0)


def _model(params: np.ndarray, gamma: np.ndarray, cone: bool) -> np.ndarray:
    c = math.exp(params[0])
    out = warn_factor(np.cos(gamma), c)
    if cone:
        delta, w = params[1], min(abs(params[2]), params[1])
        out = out * cone_factor(np.cos(gamma), delta, w)
    return out


def _best_i0(shape: np.ndarray, target: np.ndarray) -> float:
    den = float(shape @ shape)
    return float(shape @ target) / den if den > 0 else 0.0


def _search(gamma: np.ndarray, target: np.ndarray, x0: np.ndarray, cone: bool,
            ) -> tuple[np.ndarray, float]:
    def cost(p: np.ndarray) -> float:
        if cone and not (0.0 < p[1] <= math.pi / 2 + 1e-9):
            return 1e30
        s = _model(p, gamma, cone)
        r = _best_i0(s, target) * s - target
        return float(r @ r)

    from scipy.optimize import minimize

    res = minimize(cost, x0, method="Nelder-Mead",
                   options={"xatol": 1e-6, "fatol": 1e-12, "maxiter": 4000})
    return res.x, float(res.fun)


@lru_cache(maxsize=128)
def fit_surrogate(t: PhotometricTable) -> Surrogate:
    """The Warn lamp closest to ``t`` (see the module Notes); cached per table."""
    gamma = _fit_range(t)
    target = _mean_profile(t, gamma)
    beam = table_beam_field(t)
    mean_beam = max(0.5 * float(np.nansum([b for b, _ in beam.values()])), 0.5)
    x0 = np.array([math.log(max(concentration_for_beam(math.radians(min(mean_beam, 170.0))),
                                1e-3))])
    p_plain, f_plain = _search(gamma, target, x0, cone=False)
    field = max(0.5 * float(np.nansum([f for _, f in beam.values()])), 1.0)
    x0c = np.array([p_plain[0], math.radians(min(0.5 * field * 1.2, 90.0)),
                    math.radians(max(0.1 * field, 1.0))])
    p_cone, f_cone = _search(gamma, target, x0c, cone=True)
    use_cone = f_cone < 0.81 * f_plain  # the RMS lowered by more than a tenth
    p = p_cone if use_cone else p_plain
    shape = _model(p, gamma, use_cone)
    i0 = _best_i0(shape, target)
    cone_deg = math.degrees(p[1]) if use_cone else None
    soft = math.degrees(min(abs(p[2]), p[1])) if use_cone else 0.0
    partial = Surrogate(i0, math.exp(p[0]), cone_deg, soft, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return _with_errors(t, partial)


def _with_errors(t: PhotometricTable, s: Surrogate) -> Surrogate:
    gamma = _fit_range(t)
    errs = []
    for c in np.arange(0.0, 360.0, 2.0):
        f, w = plane_profile(t, c, gamma), s.relative(gamma)
        lit = np.maximum(f, w) >= 0.01 * t.peak_cd
        errs.append((w - f)[lit])
    e = np.concatenate(errs) / t.peak_cd * 100.0
    flux = _lobe_flux(s)
    bf = beam_field(lambda c, g: s.relative(g), t.peak_cd)["C0-C180"]
    fl = t.flux_lm()
    return Surrogate(s.i0_cd, s.c, s.cone_deg, s.cone_soft_deg,
                     rms_pct=float(np.sqrt(np.mean(e * e))) if len(e) else 0.0,
                     max_pct=float(np.max(np.abs(e))) if len(e) else 0.0, flux_lm=flux,
                     flux_err_pct=(flux - fl) / fl * 100.0 if fl > 0 else 0.0,
                     beam_deg=bf[0], field_deg=bf[1])


def _lobe_flux(s: Surrogate) -> float:
    """Φ [lm] = 2π ∫ I(γ) sin γ dγ of the surrogate (Simpson on 0.01° steps)."""
    g = np.linspace(0.0, math.pi, 18001)
    f = s.relative(g) * np.sin(g)
    h = g[1] - g[0]
    return float(2 * math.pi * h / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum()))
