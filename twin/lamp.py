"""The Warn lamp: concentration about the aim axis, spot cone, flaps, barn doors, attenuation.

Pure numpy functions on arrays that broadcast (typically targets × lamps). Angles in radians.

Notes
-----
Warn (1983) models a studio lamp as a point source whose intensity falls off about its
aim axis as I(γ) = I0 cos^c γ, limited by a spot cone (lit where γ ≤ δ) and by "flaps",
planes in the lamp frame outside which nothing is lit. Barn doors are the physical,
angular form of the flaps: a door limits atan2(x, z) (or atan2(y, z)) in the lamp frame.
Soft edges (as in RenderMan's spotlight) replace a hard cut by a smoothstep of width w
that is 1 at w inside the limit and 0 at the limit.

cos^c is evaluated as exp(c log cos γ), which neither overflows nor loses the tail for
c up to 10^6 and beyond, and is 0 (not NaN) for cos γ ≤ 0 when c > 0.

References
----------
D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH '83, 13-21.
D. Hearn, M. P. Baker, "Computer Graphics", 2nd ed., ch. 14 (intensity attenuation).
"""

from __future__ import annotations

import numpy as np

#: smallest positive cosine used inside log(); exp(c·log) of it underflows to 0 for c ≥ 1
TINY_COS = 1e-300


def warn_factor(cos_gamma: np.ndarray, c: np.ndarray | float) -> np.ndarray:
    """Warn concentration cos^c γ [1].

    ``cos_gamma`` cosine of the angle between the aim and the direction to the point [1];
    ``c`` Warn exponent [1], ≥ 0. c = 0 gives 1 in every direction (a bare bulb); for c > 0
    the result is 0 for γ ≥ 90°.
    """
    cg = np.clip(cos_gamma, -1.0, 1.0)
    c = np.asarray(c, float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        val = np.exp(c * np.log(np.maximum(cg, TINY_COS)))
    val = np.where(cg > 0.0, val, 0.0)
    return np.where(c == 0.0, 1.0, val)


def smoothstep(t: np.ndarray) -> np.ndarray:
    """3t² − 2t³ of t clipped to [0, 1]."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def inside(v: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float,
           soft: np.ndarray | float = 0.0) -> np.ndarray:
    """1 inside [lo, hi], 0 outside; with ``soft`` = w > 0 a smooth edge: 0 at each limit,
    1 at w inside it. Infinite limits never cut. A zero-width range lights nothing when soft."""
    soft = np.asarray(soft, float)
    if np.all(soft == 0.0):
        return ((v >= lo) & (v <= hi)).astype(float)
    w = np.where(soft > 0.0, soft, 1.0)
    with np.errstate(invalid="ignore"):
        a = smoothstep((v - lo) / w)
        b = smoothstep((hi - v) / w)
    a = np.where(np.isfinite(lo), a, 1.0)
    b = np.where(np.isfinite(hi), b, 1.0)
    hard = ((v >= lo) & (v <= hi)).astype(float)
    return np.where(soft > 0.0, a * b, hard)


def cone_factor(cos_gamma: np.ndarray, half_angle: np.ndarray | float,
                soft: np.ndarray | float = 0.0) -> np.ndarray:
    """Spot cone [1]: 1 where γ ≤ δ − w, smooth to 0 at γ = δ (hard cut at δ when w = 0).

    ``half_angle`` δ [rad] in [0, π]; ``soft`` w [rad] in [0, δ].
    """
    cg = np.clip(cos_gamma, -1.0, 1.0)
    delta = np.asarray(half_angle, float)
    soft = np.asarray(soft, float)
    hard = (cg >= np.cos(delta)).astype(float)
    if np.all(soft == 0.0):
        return hard
    gamma = np.arccos(cg)
    w = np.where(soft > 0.0, soft, 1.0)
    return np.where(soft > 0.0, smoothstep((delta - gamma) / w), hard)


def flap_factor(x: np.ndarray, y: np.ndarray, z: np.ndarray, limits: np.ndarray,
                soft: np.ndarray | float = 0.0) -> np.ndarray:
    """Warn flaps [1]: lamp-frame coordinates ``x, y, z`` [m] against ``limits`` [m]
    (…, 6) = x_min, x_max, y_min, y_max, z_min, z_max (±inf for none); ``soft`` edge [m]."""
    lim = np.asarray(limits, float)
    out = inside(x, lim[..., 0], lim[..., 1], soft)
    out *= inside(y, lim[..., 2], lim[..., 3], soft)
    if np.any(np.isfinite(lim[..., 4:6])):
        out *= inside(z, lim[..., 4], lim[..., 5], soft)
    return out


def door_factor(x: np.ndarray, y: np.ndarray, z: np.ndarray, limits: np.ndarray,
                soft: np.ndarray | float = 0.0) -> np.ndarray:
    """Barn doors [1]: lit where atan2(x, z) ∈ [x_min, x_max] and atan2(y, z) ∈ [y_min, y_max].

    ``x, y, z`` lamp-frame coordinates [m]; ``limits`` (…, 4) [rad] in [−π, π];
    ``soft`` edge width [rad]. With hard edges and every limit inside (−π/2, π/2) the test
    runs on z·tan(limit) without any arctangent.
    """
    lim = np.asarray(limits, float)
    soft = np.asarray(soft, float)
    if np.all(soft == 0.0) and np.all(np.abs(lim) < 0.5 * np.pi):
        t = np.tan(lim)
        ok = z >= 0.0
        ok &= (x >= z * t[..., 0]) & (x <= z * t[..., 1])
        ok &= (y >= z * t[..., 2]) & (y <= z * t[..., 3])
        return ok.astype(float)
    ax = np.arctan2(x, z)
    ay = np.arctan2(y, z)
    return inside(ax, lim[..., 0], lim[..., 1], soft) * inside(ay, lim[..., 2], lim[..., 3], soft)


def attenuation_factor(d2: np.ndarray, coeffs: np.ndarray | None = None,
                       radius: np.ndarray | float = 0.0) -> np.ndarray:
    """Distance factor f(d) [1/m²].

    Physical (``coeffs`` None): f = 1/(d² + r²), the inverse-square law regularised by the
    emitting-disc radius r [m]; for a Lambertian disc (c = 1) this is exact on the axis,
    E = I0/(r² + h²). Hearn–Baker (``coeffs`` = a0, a1, a2 in [1], [1/m], [1/m²]):
    f = min(1, 1/(a0 + a1 d + a2 d²)). ``d2`` squared distance [m²], already floored > 0.
    """
    if coeffs is None:
        return 1.0 / (d2 + np.asarray(radius, float) ** 2)
    a = np.asarray(coeffs, float)
    denom = a[..., 0] + a[..., 1] * np.sqrt(d2) + a[..., 2] * d2
    with np.errstate(divide="ignore"):
        return np.minimum(1.0, 1.0 / denom)


def concentration_for_beam(beam_angle: float) -> float:
    """Warn exponent c [1] whose intensity is 50% at half the beam angle θ_b [rad]:
    c = ln 0.5 / ln cos(θ_b / 2)."""
    return float(np.log(0.5) / np.log(np.cos(0.5 * beam_angle)))


def warn_flux(intensity_cd: float, c: float, half_angle: float = np.pi) -> float:
    """Luminous flux Φ [lm] of a Warn lamp cut at half-angle γ [rad]:
    Φ = 2π I0 (1 − cos^(c+1) γ) / (c + 1), for γ ≤ π/2 when c > 0."""
    g = min(half_angle, np.pi / 2) if c > 0 else half_angle
    cg = np.cos(g)
    tail = float(np.exp((c + 1) * np.log(cg))) if cg > 0 else (cg if c == 0 else 0.0)
    return float(2 * np.pi * intensity_cd * (1 - tail) / (c + 1))
