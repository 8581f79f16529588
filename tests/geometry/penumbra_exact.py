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

:func:`scene_of` builds such scenes (a :class:`Case`: random occluders, receivers at random
places in their penumbrae) with their exact lux; :func:`estimates` predicts them with many
seeds, :func:`coverage` counts how often lux_err covers the exact value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin import geometry as g
from twin.direct import LUMA
from twin.fidelity import predict_at_fidelity
from twin.scene import Lamp, Scene, Target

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


H, A, I0 = 2.0, 0.3, 1000.0
SECTIONS = 256
WHITE = (1.0, 1.0, 1.0)
AMBER = (1.0, 0.3, 0.05)
GEL = (0.7, 0.4, 0.1)


@dataclass(frozen=True)
class Case:
    """A scene family: ``kind`` "half" (half-plane) or "disc"; ``radius`` the lamp's [m];
    ``z_o`` the occluder's height range [m]; ``b`` the projected disc radius [m] (disc);
    ``span`` the range of the projected offset, in lamp radii (half: the line's offset s / a;
    disc: the projected centre's distance / (a + b)); ``kt`` the occluder's RGB
    transmittance, ``color`` the lamp's; ``far``: the occluder moved 50 m away."""

    name: str
    kind: str
    radius: float = A
    z_o: tuple[float, float] = (0.6, 1.4)
    b: float = 0.2
    span: tuple[float, float] = (-0.95, 0.95)
    kt: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float] = WHITE
    far: bool = False


def scene_of(case: Case, rng: np.random.Generator, n_t: int):
    """A random occluder of the case and ``n_t`` receivers: (Scene, Mesh, exact lux (T,),
    unshadowed lux (T,))."""
    z_o = rng.uniform(*case.z_o)
    k = 1.0 - H / z_o  # receiver p projects an occluder point o (xy) to p k + o H/z_o
    phi = rng.uniform(0.0, 2 * np.pi)
    u = np.array([np.cos(phi), np.sin(phi)])
    w = np.array([-u[1], u[0]])
    mat = g.SurfaceMaterial(reflectance=(0.0,) * 3, transmittance=case.kt)
    a = case.radius
    if case.kind == "half":
        s = rng.uniform(*case.span, n_t) * a  # the projected line's offset from the centre
        xy = (s / k)[:, None] * u + rng.uniform(-0.3, 0.3, n_t)[:, None] * w * abs(1 / k)
        mesh = g.transformed(g.transformed(g.quad((40.0, 40.0), mat), g.transform_matrix(
            (20.0, 0.0, 0.0))), g.transform_matrix((0.0, 0.0, z_o), (0, 0, np.degrees(phi))))
        frac = segment_fraction(a, H, xy, np.broadcast_to(u, (n_t, 2)), s)
    else:
        b = case.b * z_o / H
        bp = polygon_radius(b, SECTIONS) * H / z_o  # projected radius (the polygon's area)
        dist = rng.uniform(*case.span, n_t) * (a + bp)
        ang = rng.uniform(0, 2 * np.pi, n_t)
        m = dist[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        xy = m / k
        mesh = g.transformed(g.disc(b, SECTIONS, mat), g.transform_matrix((0.0, 0.0, z_o)))
        frac = lens_fraction(a, H, xy, m, np.full(n_t, bp))
    if case.far:
        mesh = g.transformed(mesh, g.transform_matrix((50.0, 50.0, 0.0)))
        frac = np.zeros(n_t)
    lamp = Lamp("disc", (0.0, 0.0, H), (0.0, 0.0, -1.0), I0, color=case.color, radius_m=a)
    sc = Scene((lamp,), tuple(Target(f"t{i}", (float(x), float(y), 0.0))
                              for i, (x, y) in enumerate(xy)))
    direct = predict_at_fidelity(sc, None, "direct")
    vis = 1.0 - (1.0 - np.asarray(case.kt))[None] * frac[:, None]  # (T, 3)
    rgb = np.asarray(case.color) / (np.asarray(case.color) @ LUMA)  # the lamp's normalised tint
    exact = direct.per_lamp[:, 0] * ((rgb[None] * vis) @ LUMA)
    return sc, mesh, exact, direct.lux


def estimates(case: Case, samples: int, scenes: int, targets: int, seeds: int,
              caster: str = "auto", rng_seed: int = 1,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``scenes`` random occluders of ``case`` with ``targets`` receivers each, predicted at
    the soft level with ``samples`` disc samples and seeds 0 … ``seeds`` − 1: the errors
    lux − exact, the lux_err and the unshadowed lux of every estimate [lx]."""
    rng = np.random.default_rng(rng_seed)
    err, bar, scale = [], [], []
    for _ in range(scenes):
        sc, mesh, exact, full = scene_of(case, rng, targets)
        for seed in range(seeds):
            p = predict_at_fidelity(sc, mesh, "soft", samples=samples, seed=seed,
                                    caster=caster)
            err.append(p.lux - exact)
            bar.append(p.lux_err)
            scale.append(full)
    return np.concatenate(err), np.concatenate(bar), np.concatenate(scale)


def coverage(err: np.ndarray, bar: np.ndarray, full: np.ndarray, k: float) -> float:
    """The share of estimates with |error| ≤ k·lux_err (+ 1e-12 of the unshadowed lux: the
    oracle's rounding where the answer is exactly 0 or 1)."""
    return float(np.mean(np.abs(err) <= k * bar + 1e-12 * full))
