"""Hearn & Baker reflected light: ambient, Lambert diffuse, Blinn/Phong specular; Snell refraction.

Notes
-----
The Hearn & Baker illumination model gives the light reflected toward a viewer as

    I = k_a I_a + Σ_i f(d_i) I_i [k_d (N·L_i) + k_s (N·H_i)^n_s],   H = (L + V)/|L + V|

(Blinn's halfway-vector form; Phong's original uses (V·R)^n_s with R = 2(N·L)N − L).
In photometric units f(d) I (N·L) is the illuminance E [lx], so with E⊥ = f(d) I the
illuminance at normal incidence, the reflected luminance [cd/m²] is

    L_v = (1/π) [k_a E_a + Σ_i (k_d E_i + k_s E⊥_i (N·H_i)^n_s)]

which is exact (L = ρE/π) for the Lambertian part. Specular light needs both the lamp and
the viewer in front of the surface; where V = −L the halfway vector is undefined and there
is no highlight. n_s = ∞ is a perfect mirror: 1 where exactly aligned, else 0.

Refraction (Snell): η_i sin θ_i = η_t sin θ_t; with L the unit vector toward the incoming
light and N the normal on its side, T = (η cos θ_i − cos θ_t) N − η L, η = η_i/η_t. When
η sin θ_i > 1 the light is totally internally reflected (R = 2(N·L)N − L).

References
----------
D. Hearn, M. P. Baker, "Computer Graphics", 2nd ed., §14-2 (basic illumination models),
§14-5 (transparency). J. F. Blinn, "Models of light reflection for computer synthesized
pictures", SIGGRAPH '77.
"""

from __future__ import annotations

import numpy as np

from twin.vec import dot, norm, unit

#: |L + V| below this (relative) leaves the halfway vector undefined: no highlight
HALFWAY_EPS = 1e-12
#: a mirror (n_s = ∞) reflects where cos ≥ 1 − MIRROR_EPS
MIRROR_EPS = 4 * np.finfo(float).eps
TINY = 1e-300


def lobe(cos_angle: np.ndarray, n_s: float | np.ndarray) -> np.ndarray:
    """Specular lobe cos^n_s [1] of a clamped cosine; 0 where cos ≤ 0; n_s = ∞ is a mirror."""
    x = np.clip(cos_angle, -1.0, 1.0)
    n = np.asarray(n_s, float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        finite = np.exp(n * np.log(np.maximum(x, TINY)))
    finite = np.where(n == 0, 1.0, finite)
    mirror = (x >= 1.0 - MIRROR_EPS).astype(float)
    return np.where(x > 0.0, np.where(np.isinf(n), mirror, finite), 0.0)


def halfway(light: np.ndarray, view: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Halfway vector H = (L + V)/|L + V| and a mask of where it is defined (L ≠ −V)."""
    s = np.asarray(light, float) + np.asarray(view, float)
    ok = norm(s) > HALFWAY_EPS
    return unit(s), ok


def blinn_specular(normal: np.ndarray, light: np.ndarray, view: np.ndarray,
                   n_s: float | np.ndarray) -> np.ndarray:
    """(N·H)^n_s [1] where the lamp and the viewer are both in front, else 0."""
    h, ok = halfway(light, view)
    front = (dot(normal, light) > 0) & (dot(normal, view) > 0) & ok
    return np.where(front, lobe(dot(normal, h), n_s), 0.0)


def phong_specular(normal: np.ndarray, light: np.ndarray, view: np.ndarray,
                   n_s: float | np.ndarray) -> np.ndarray:
    """(V·R)^n_s [1] with R = 2(N·L)N − L, where the lamp and viewer are in front, else 0."""
    nl = dot(normal, light)
    r = 2.0 * nl[..., None] * normal - light
    front = (nl > 0) & (dot(normal, view) > 0)
    return np.where(front, lobe(dot(view, r), n_s), 0.0)


def refract(light: np.ndarray, normal: np.ndarray, eta_i: float | np.ndarray,
            eta_t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Snell refraction of the light arriving from direction ``light`` (unit, toward the light,
    on the side of ``normal``). Returns (T, tir): the transmitted unit direction, and a mask of
    total internal reflection, where T is the mirror direction instead. ``eta_*`` [1]."""
    L = np.asarray(light, float)
    N = np.asarray(normal, float)
    eta = np.asarray(eta_i, float) / np.asarray(eta_t, float)
    cos_i = np.clip(dot(N, L), -1.0, 1.0)
    sin2_t = eta * eta * np.maximum(0.0, 1.0 - cos_i * cos_i)
    tir = sin2_t > 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    t = (eta * cos_i - cos_t)[..., None] * N - eta[..., None] * L
    r = 2.0 * cos_i[..., None] * N - L
    return unit(np.where(tir[..., None], r, t)), tir
