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
c up to 10^6 and beyond, and is 0 (not NaN) for cos γ ≤ 0 when c > 0. A whole c in
[1, INT_C_MAX] (c = 1 is the common soft box) is evaluated by binary powering instead
(:func:`whole_power`: at most 10 squarings and 10 products), the same products in the same
order as the compiled kernel (twin/_native/warn_kernel.h, twin_warn_ipow), so the two paths
agree to the bit. Its relative error grows as c/2 to c ulp, that of exp(c log x) as
|c log x| ulp (≤ ~745 ulp where the result is a normal number): up to c = 1024 the products
are the more accurate (measured against 200-bit mpmath), and cheaper than exp + log (in C
2–4×, 1.7× at c = 1024; in numpy about even, its exp and log being vectorised).

References
----------
D. R. Warn, "Lighting controls for synthetic images", SIGGRAPH '83, 13-21.
D. Hearn, M. P. Baker, "Computer Graphics", 2nd ed., ch. 14 (intensity attenuation).
"""

from __future__ import annotations

import numpy as np

#: smallest positive cosine used inside log(); exp(c·log) of it underflows to 0 for c ≥ 1
TINY_COS = 1e-300
#: largest whole Warn exponent c evaluated by multiplication (warn_kernel.h TWIN_WARN_INT_C_MAX)
INT_C_MAX = 1024


def whole_power(b: np.ndarray | float, n: np.ndarray | int) -> np.ndarray:
    """b^n [1] for whole n ≥ 1 (arrays that broadcast), by binary powering.

    Right to left over the bits of n: r = b if n is odd else 1, then b ← b², r ← r·b for
    each further set bit, the products of the compiled kernel's twin_warn_ipow in its order.
    For b in [0, 1] an underflow gives 0, never NaN or inf.
    """
    b, n = np.broadcast_arrays(np.asarray(b, float), np.asarray(n, np.int64))
    with np.errstate(under="ignore"):
        if n.size and n.min() == n.max():  # one exponent (one lamp, or all alike): no masks
            return _one_power(b, int(n.flat[0]))
        r = np.where(n & 1, b, 1.0)
        n = n >> 1
        while n.any():
            b = b * b
            r = np.where(n & 1, r * b, r)
            n = n >> 1
    return r


def _one_power(b: np.ndarray, n: int) -> np.ndarray:
    """whole_power for a single exponent n ≥ 1: the same products, no per-element masks."""
    r = b.copy() if n & 1 else np.ones_like(b)
    sq = None
    while n := n >> 1:
        sq = b * b if sq is None else np.multiply(sq, sq, out=sq)  # in place after the first
        if n & 1:
            r *= sq
    return r


def warn_factor(cos_gamma: np.ndarray, c: np.ndarray | float) -> np.ndarray:
    """Warn concentration cos^c γ [1].

    ``cos_gamma`` cosine of the angle between the aim and the direction to the point [1];
    ``c`` Warn exponent [1], ≥ 0. c = 0 gives 1 in every direction (a bare bulb); for c > 0
    the result is 0 for γ ≥ 90°. A whole c in [1, INT_C_MAX] by :func:`whole_power`, any
    other by exp(c log cos γ) (Notes of the module).
    """
    cg = np.clip(cos_gamma, -1.0, 1.0)
    c = np.asarray(c, float)
    whole = (c >= 1.0) & (c <= INT_C_MAX) & (c == np.floor(c))  # by multiplication
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        if np.all(whole):
            val = whole_power(np.maximum(cg, 0.0), c.astype(np.int64))
        else:
            val = np.exp(c * np.log(np.maximum(cg, TINY_COS)))
            if np.any(whole):
                n = np.where(whole, c, 1.0).astype(np.int64)
                val = np.where(whole, whole_power(np.maximum(cg, 0.0), n), val)
    val = np.where(cg > 0.0, val, 0.0)
    # on the axis cos^c = 1 for every c, c = inf too (where exp(inf · log 1) is NaN)
    val = np.where(cg >= 1.0, 1.0, val)
    return np.where(c == 0.0, 1.0, val)


def smoothstep(t: np.ndarray) -> np.ndarray:
    """3t² − 2t³ of t clipped to [0, 1]."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _banded(outer: np.ndarray, inner: np.ndarray, band_value) -> np.ndarray:
    """1 where ``inner``, 0 outside ``outer``, ``band_value(index)`` on the band between.

    The band of a soft edge is usually a small part of the points: the smooth (and costly)
    edge function is evaluated there only."""
    out = inner.astype(float)
    band = outer & ~inner
    if band.any():
        idx = np.nonzero(band)
        out[idx] = band_value(idx)
    return out


def _at(a: np.ndarray | float, shape: tuple[int, ...], idx: tuple[np.ndarray, ...]) -> np.ndarray:
    return np.broadcast_to(np.asarray(a, float), shape)[idx]


def inside(v: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float,
           soft: np.ndarray | float = 0.0) -> np.ndarray:
    """1 inside [lo, hi], 0 outside; with ``soft`` = w > 0 a smooth edge: 0 at each limit,
    1 at w inside it. Infinite limits never cut. A zero-width range lights nothing when soft."""
    v = np.asarray(v, float)
    outer = (v >= lo) & (v <= hi)
    soft = np.asarray(soft, float)
    if np.all(soft == 0.0):
        return outer.astype(float)
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    inner = outer & (v >= lo_a + soft) & (v <= hi_a - soft)

    def edge(idx: tuple[np.ndarray, ...]) -> np.ndarray:
        return _soft_window(v[idx], _at(lo_a, v.shape, idx), _at(hi_a, v.shape, idx),
                            _at(soft, v.shape, idx))

    return _banded(outer, inner, edge)


def _soft_window(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """smoothstep((v − lo)/w) · smoothstep((hi − v)/w), an infinite limit counting as 1;
    a hard (w = 0) limit is a step."""
    ws = np.where(w > 0.0, w, 1.0)
    with np.errstate(invalid="ignore", over="ignore"):  # a tiny w: ±inf, clipped to 0 or 1
        a = np.where(w > 0.0, smoothstep((v - lo) / ws), (v >= lo).astype(float))
        b = np.where(w > 0.0, smoothstep((hi - v) / ws), (v <= hi).astype(float))
    return np.where(np.isfinite(lo), a, 1.0) * np.where(np.isfinite(hi), b, 1.0)


def cone_factor(cos_gamma: np.ndarray, half_angle: np.ndarray | float,
                soft: np.ndarray | float = 0.0) -> np.ndarray:
    """Spot cone [1]: 1 where γ ≤ δ − w, smooth to 0 at γ = δ (hard cut at δ when w = 0).

    ``half_angle`` δ [rad] in [0, π]; ``soft`` w [rad] in [0, δ]. The test runs on cosines;
    arccos is taken only on the soft edge's band.
    """
    cg = np.clip(cos_gamma, -1.0, 1.0)
    delta = np.asarray(half_angle, float)
    soft = np.asarray(soft, float)
    outer = cg >= np.cos(delta)
    if np.all(soft == 0.0):
        return outer.astype(float)
    inner = outer & (cg >= np.cos(np.maximum(delta - soft, 0.0)))

    def edge(idx: tuple[np.ndarray, ...]) -> np.ndarray:
        w = _at(soft, cg.shape, idx)
        d = _at(delta, cg.shape, idx)
        return np.where(w > 0.0, smoothstep((d - np.arccos(cg[idx])) / np.where(w > 0, w, 1.0)),
                        1.0)

    return _banded(outer, inner, edge)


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


def open_doors(limits: np.ndarray) -> np.ndarray:
    """Door limits [rad] with a side opened to ±π (180°: no door there) as ±inf, so that a
    soft edge does not dim behind the lamp, where atan2 reaches ±π."""
    lim = np.asarray(limits, float)
    return np.where(np.abs(lim) >= np.pi, np.copysign(np.inf, lim), lim)


def door_tangents(limits: np.ndarray, soft: np.ndarray | float = 0.0) -> np.ndarray | None:
    """Tangents [1] of the door limits and of their soft edges' inner limits, (…, 8):
    x_min, x_max, y_min, y_max, then the same moved w inside (toward the middle, never past
    it). None when a limit lies outside (−π/2, π/2), where only the arctangent test works."""
    lim = np.asarray(limits, float)
    if not np.all(np.abs(lim) < 0.5 * np.pi):
        return None
    w = np.asarray(soft, float)[..., None]
    lo, hi = lim[..., 0::2], lim[..., 1::2]
    mid = 0.5 * (lo + hi)
    inner = np.empty_like(lim)
    inner[..., 0::2] = np.minimum(lo + w, mid)
    inner[..., 1::2] = np.maximum(hi - w, mid)
    return np.concatenate([np.tan(lim), np.tan(inner)], axis=-1)


def door_factor(x: np.ndarray, y: np.ndarray, z: np.ndarray, limits: np.ndarray,
                soft: np.ndarray | float = 0.0, tangents: np.ndarray | None = None,
                ) -> np.ndarray:
    """Barn doors [1]: lit where atan2(x, z) ∈ [x_min, x_max] and atan2(y, z) ∈ [y_min, y_max].

    ``x, y, z`` lamp-frame coordinates [m]; ``limits`` (…, 4) [rad] in [−π, π];
    ``soft`` edge width [rad]; ``tangents`` the precomputed :func:`door_tangents`, if any.
    When every limit lies inside (−π/2, π/2) the tests run on z·tan(limit) (for z ≥ 0,
    atan2(u, z) ≤ θ ⟺ u ≤ z tan θ), and an arctangent is taken only on soft edges' bands.
    A side opened to ±π has no door, hence no soft edge (:func:`open_doors`).
    """
    lim = np.asarray(limits, float)
    soft = np.asarray(soft, float)
    tg = door_tangents(lim, soft) if tangents is None else np.asarray(tangents, float)
    if tg is None:
        ax, ay = np.arctan2(x, z), np.arctan2(y, z)
        lim = open_doors(lim)
        return inside(ax, lim[..., 0], lim[..., 1], soft) * inside(ay, lim[..., 2],
                                                                    lim[..., 3], soft)
    front = z >= 0.0
    return (_door_axis(x, z, front, lim[..., 0], lim[..., 1], soft, tg[..., 0], tg[..., 1],
                       tg[..., 4], tg[..., 5])
            * _door_axis(y, z, front, lim[..., 2], lim[..., 3], soft, tg[..., 2], tg[..., 3],
                         tg[..., 6], tg[..., 7]))


def _door_axis(u: np.ndarray, z: np.ndarray, front: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               soft: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, t_lo_in: np.ndarray,
               t_hi_in: np.ndarray) -> np.ndarray:
    outer = front & (u >= z * t_lo) & (u <= z * t_hi)
    if np.all(soft == 0.0):
        return outer.astype(float)
    inner = outer & (u >= z * t_lo_in) & (u <= z * t_hi_in)
    inner &= ~((soft > 0.0) & (t_lo_in >= t_hi_in))

    def edge(idx: tuple[np.ndarray, ...]) -> np.ndarray:
        ang = np.arctan2(u[idx], z[idx])
        return _soft_window(ang, _at(lo, u.shape, idx), _at(hi, u.shape, idx),
                            _at(soft, u.shape, idx))

    return _banded(outer, inner, edge)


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
    with np.errstate(divide="ignore", over="ignore"):  # a tiny denominator: factor 1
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
