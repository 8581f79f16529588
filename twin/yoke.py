"""The yoke of a moving light: pan and tilt [rad] → the beam direction, and back.

A moving head pans about its yoke axis and tilts the head in the yoke. With the beam along
the unit ``axis`` at tilt = ``tilt_home`` and leaning towards the unit ``zero`` (normal to
``axis``) for a positive tilt at pan = ``pan_home``, the aim is

    a(p, t) = cos τ · n + sin τ · (cos φ · e1 + sin φ · e2),   φ = p − p0, τ = t − t0,

with n = axis, e1 = zero, e2 = n × e1 (a positive pan turns right-handed about n). Pan and
tilt travel only within ``pan_range`` and ``tilt_range`` (the motor limits, from the
profile's Pan/Tilt angles); :func:`angles` finds the reachable (pan, tilt) of a direction
nearest to a given pose, or None when none is reachable.

Notes
-----
∂a/∂p = sin τ · (−sin φ · e1 + cos φ · e2); ∂a/∂t = −sin τ · n + cos τ · (cos φ · e1 +
sin φ · e2). Every direction d has the solutions τ = ±acos(d·n), φ = atan2(d·e2, d·e1)
(+ π for the negative τ), each repeated every 2π in pan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Yoke:
    """``axis``, ``zero`` unit vectors (see the module docstring); ``pan_home``,
    ``tilt_home`` [rad]; ``pan_range``, ``tilt_range`` (lo, hi) [rad] of travel."""

    axis: Vec3
    zero: Vec3
    pan_home: float
    tilt_home: float
    pan_range: tuple[float, float]
    tilt_range: tuple[float, float]

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = np.asarray(self.axis, float)
        e1 = np.asarray(self.zero, float)
        return n, e1, np.cross(n, e1)


def make_yoke(axis: Vec3, zero_hint: Vec3, pan_range: tuple[float, float],
              tilt_range: tuple[float, float], pan_home: float | None = None,
              tilt_home: float | None = None) -> Yoke:
    """A yoke with ``axis`` (normalised) and ``zero`` = ``zero_hint`` made normal to it
    (any normal when the hint is parallel); homes default to the middle of the ranges."""
    n = np.asarray(axis, float)
    n = n / np.linalg.norm(n)
    h = np.asarray(zero_hint, float)
    e1 = h - (h @ n) * n
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 = e1 / np.linalg.norm(e1)
    ph = 0.5 * (pan_range[0] + pan_range[1]) if pan_home is None else pan_home
    th = 0.5 * (tilt_range[0] + tilt_range[1]) if tilt_home is None else tilt_home
    return Yoke(axis=tuple(n), zero=tuple(e1), pan_home=float(ph), tilt_home=float(th),
                pan_range=tuple(map(float, pan_range)), tilt_range=tuple(map(float, tilt_range)))


def aim(yoke: Yoke, pan: float, tilt: float) -> np.ndarray:
    """The beam direction (unit) at ``pan``, ``tilt`` [rad]."""
    n, e1, e2 = yoke.basis()
    p, t = pan - yoke.pan_home, tilt - yoke.tilt_home
    return math.cos(t) * n + math.sin(t) * (math.cos(p) * e1 + math.sin(p) * e2)


def aim_derivatives(yoke: Yoke, pan: float, tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """(∂aim/∂pan, ∂aim/∂tilt) [1/rad] at ``pan``, ``tilt``."""
    n, e1, e2 = yoke.basis()
    p, t = pan - yoke.pan_home, tilt - yoke.tilt_home
    radial = math.cos(p) * e1 + math.sin(p) * e2
    return (math.sin(t) * (-math.sin(p) * e1 + math.cos(p) * e2),
            -math.sin(t) * n + math.cos(t) * radial)


def angles(yoke: Yoke, direction: Vec3 | np.ndarray, near: tuple[float, float] | None = None,
           tol: float = 1e-9) -> tuple[float, float] | None:
    """The reachable (pan, tilt) [rad] that aims along ``direction``, nearest (in the larger
    of the two moves) to ``near`` (default: home); None when out of reach."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    n, e1, e2 = yoke.basis()
    tau = math.acos(min(max(float(d @ n), -1.0), 1.0))
    phi = math.atan2(float(d @ e2), float(d @ e1)) if tau > 1e-12 else 0.0
    p0, t0 = near if near is not None else (yoke.pan_home, yoke.tilt_home)
    (plo, phi_), (tlo, thi) = yoke.pan_range, yoke.tilt_range
    best: tuple[float, float, float] | None = None
    for ph, ta in ((phi, tau), (phi + math.pi, -tau)):
        t = yoke.tilt_home + ta
        if not tlo - tol <= t <= thi + tol:
            continue
        base = yoke.pan_home + ph
        k0 = math.ceil((plo - tol - base) / (2 * math.pi))
        k = k0
        while base + 2 * math.pi * k <= phi_ + tol:
            p = base + 2 * math.pi * k
            cost = max(abs(p - p0), abs(t - t0))
            if best is None or cost < best[0] - 1e-12:
                best = (cost, min(max(p, plo), phi_), min(max(t, tlo), thi))
            k += 1
    return None if best is None else (best[1], best[2])
