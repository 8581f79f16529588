"""Exact soft-shadow answers (an oracle for tests and benchmarks/softcov.py): a horizontal
disc lamp aimed straight down, receivers on z = 0 facing up, occluders in planes parallel to
the lamp — a half-plane or a disc.

Notes
-----
The soft level's disc visibility (:mod:`twin.sampling`) is the weighted visible fraction
V = ∫_vis w dA / ∫_disc w dA with w = cos θ_e cos θ_r / d². With the lamp disc (radius a) at
height H above the receiver, aimed down, and the receiver facing up, cos θ_e = cos θ_r = H/d,
so w = H²/(H² + ρ²)², ρ the horizontal distance of the disc point from the receiver.

An occluder in the plane z = z_o projects from the receiver onto the lamp's plane scaled by
H/z_o about the receiver: a half-plane to a half-plane (the disc loses a segment), a disc of
radius b to a disc of radius bH/z_o (the disc loses a lens). With the occluder's
transmittance k_t per channel, V_c = 1 − (1 − k_t,c) F, F the occluded weighted fraction.

The whole disc (Guide §2, the off-axis Lambertian disc, r0 the receiver's horizontal offset):
∫_disc w dA = (π/2) [1 − (Z − 2a²)/√(Z² − 4a²r0²)], Z = H² + r0² + a².

A region bounded by a circle's chord in y (its centre on the x axis) between two x limits:
the inner y integral is closed form, with A = H² + X², X and Y relative to the receiver,

    ∫ H²/(A + Y²)² dY = H² [Y/(2A(A + Y²)) + atan(Y/√A)/(2A^{3/2})],

and the outer one runs along the circle, x = x_c + R cos θ, where the integrand is smooth
(Gauss–Legendre in θ, 96 nodes: converged to rounding; checked in test_penumbra_exact.py
against the closed form for the whole disc and the unweighted areas far away).
"""

from __future__ import annotations

import numpy as np

#: Gauss–Legendre nodes of the outer integral
NODES = 96
_X, _W = np.polynomial.legendre.leggauss(NODES)


def disc_integral(a: float | np.ndarray, h: float, r0: np.ndarray) -> np.ndarray:
    """∫ w dA [1] over a disc of radius ``a`` [m] at height ``h`` [m], receiver offset ``r0``
    (T,) [m] horizontally from its centre."""
    r0, a = np.asarray(r0, float), np.asarray(a, float)
    z = h * h + r0 * r0 + a * a
    return 0.5 * np.pi * (1.0 - (z - 2 * a * a) / np.sqrt(z * z - 4 * a * a * r0 * r0))


def _inner(h: float, x: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray:
    """∫_{y0}^{y1} h²/(h² + x² + y²)² dy, elementwise (receiver at the origin)."""
    a = h * h + x * x

    def g(y):
        return y / (2 * a * (a + y * y)) + np.arctan(y / np.sqrt(a)) / (2 * a ** 1.5)

    return h * h * (g(y1) - g(y0))


def _under_circle(h, px, py, xc, rad, th_a, th_b):
    """∫ over x = xc + rad cos θ, θ from th_a to th_b (T,), of the chord |y| ≤ rad sin θ, of w
    for receivers at (px, py) (T,) in the same frame: ∫ inner(x) rad sin θ dθ."""
    th_a, th_b = np.broadcast_arrays(np.asarray(th_a, float), np.asarray(th_b, float))
    half = 0.5 * (th_b - th_a)
    th = 0.5 * (th_a + th_b)[..., None] + half[..., None] * _X  # (T, NODES)
    x = xc[..., None] + rad[..., None] * np.cos(th)
    yh = rad[..., None] * np.sin(th)
    f = _inner(h, x - px[..., None], -yh - py[..., None], yh - py[..., None]) * yh
    return np.abs(half) * (f @ _W)


def segment_fraction(a: float, h: float, rel: np.ndarray, u: np.ndarray, s: np.ndarray,
                     ) -> np.ndarray:
    """Weighted fraction F (T,) [1] of the lamp disc (radius ``a``, height ``h``) on the side
    u·(q − c) > s of a line in its plane; ``rel`` (T, 2) = receiver − disc centre, ``u`` (T, 2)
    unit normals of the lines, ``s`` (T,) their offsets [m]."""
    rel, u = np.asarray(rel, float), np.asarray(u, float)
    s = np.clip(np.asarray(s, float), -a, a)
    px = np.einsum("ij,ij->i", rel, u)
    py = u[:, 0] * rel[:, 1] - u[:, 1] * rel[:, 0]
    t = len(px)
    part = _under_circle(h, px, py, np.zeros(t), np.full(t, a), np.zeros(t), np.arccos(s / a))
    return np.clip(part / disc_integral(a, h, np.hypot(px, py)), 0.0, 1.0)


def lens_fraction(a: float, h: float, rel: np.ndarray, m: np.ndarray, b: np.ndarray,
                  ) -> np.ndarray:
    """Weighted fraction F (T,) [1] of the lamp disc (radius ``a``, height ``h``) inside a disc
    of radius ``b`` (T,) centred at ``m`` (T, 2) (relative to the lamp's centre, in its plane);
    ``rel`` (T, 2) = receiver − lamp centre [m]."""
    rel, m = np.asarray(rel, float), np.asarray(m, float)
    b = np.broadcast_to(np.asarray(b, float), (len(rel),)).copy()
    d = np.hypot(m[:, 0], m[:, 1])
    full = disc_integral(a, h, np.hypot(rel[:, 0], rel[:, 1]))
    out = np.zeros(len(rel))
    umbra = d + a <= b
    out[umbra] = 1.0
    inside = (d + b <= a) & ~umbra  # the small disc lies within the lamp
    if inside.any():
        r0 = np.hypot(*(rel[inside] - m[inside]).T)
        out[inside] = disc_integral(b[inside], h, r0) / full[inside]
    lens = (d < a + b) & ~umbra & ~inside
    if lens.any():
        out[lens] = _lens(a, h, rel[lens], m[lens], d[lens], b[lens]) / full[lens]
    return np.clip(out, 0.0, 1.0)


def _lens(a, h, rel, m, d, b):
    """∫ w over the lens of the lamp disc (centre 0, radius a) and a disc (centre m at
    distance d, radius b) that cross: in the frame whose x axis points at m, the small disc
    bounds x ≤ x*, the lamp disc x ≥ x* (x* where the circles cross)."""
    u = m / d[:, None]
    px = np.einsum("ij,ij->i", rel, u)
    py = u[:, 0] * rel[:, 1] - u[:, 1] * rel[:, 0]
    xs = (d * d + a * a - b * b) / (2 * d)
    t = len(d)
    left = _under_circle(h, px, py, d, b, np.arccos(np.clip((xs - d) / b, -1, 1)),
                         np.full(t, np.pi))
    right = _under_circle(h, px, py, np.zeros(t), np.full(t, a), np.zeros(t),
                          np.arccos(np.clip(xs / a, -1, 1)))
    return left + right


def polygon_radius(b: float, sections: int) -> float:
    """Radius [m] of the circle with the area of ``twin.geometry.disc(b, sections)`` (its
    rim vertices lie on the circle of radius b)."""
    return b * float(np.sqrt(sections * np.sin(2 * np.pi / sections) / (2 * np.pi)))
