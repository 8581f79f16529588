"""Guarded vector helpers (float64): safe norms and normalisation, dot products, lamp frames."""

from __future__ import annotations

import numpy as np


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis, robust to overflow and underflow (hypot form)."""
    v = np.asarray(v, float)
    scale = np.max(np.abs(v), axis=-1, keepdims=True)
    safe = np.where(scale > 0, scale, 1.0)
    return (scale * np.sqrt(np.sum((v / safe) ** 2, axis=-1, keepdims=True)))[..., 0]


def unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    """``v`` scaled to unit length along the last axis; ``fallback`` (or 0) where |v| = 0."""
    v = np.asarray(v, float)
    n = norm(v)[..., None]
    ok = n > 0
    out = np.where(ok, v / np.where(ok, n, 1.0), 0.0)
    if fallback is not None:
        out = np.where(ok, out, np.broadcast_to(fallback, out.shape))
    return out


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product along the last axis."""
    return np.sum(np.asarray(a, float) * np.asarray(b, float), axis=-1)


def lamp_frame(aim: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Orthonormal lamp frame, rows (x, y, z) in world coordinates.

    +z is the aim; +y the projection of ``up`` onto the plane normal to the aim (world +y if
    ``up`` is parallel to the aim, world +x if that is parallel too); +x = y × z.
    Accepts single vectors (3,) or stacks (..., 3) and returns (3, 3) or (..., 3, 3).
    """
    z = unit(aim)
    if np.any(norm(z) == 0):
        raise ValueError("aim must not be a zero-length vector")
    y = np.full(z.shape, np.nan)
    for cand in (np.asarray(up, float), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        need = np.isnan(y[..., 0])
        if not np.any(need):
            break
        cand = np.broadcast_to(cand, z.shape)
        proj = cand - dot(cand, z)[..., None] * z
        good = norm(proj) > 1e-9 * norm(cand)
        y = np.where((need & good)[..., None], unit(proj), y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-2)
