"""Helpers of the render tests: a pinhole camera written out by hand (not twin.render.camera), and
ray–plane geometry, so the expected images come from geometry, not from the renderer."""

from __future__ import annotations

import math

import numpy as np


def cam_axes(pos, look_at, up=(0.0, 0.0, 1.0)):
    f = np.subtract(look_at, pos).astype(float)
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return r, u, f


def pixel_dirs(pos, look_at, fov_deg, w, h, up=(0.0, 0.0, 1.0)):
    """(h, w, 3) unit directions through pixel centres, horizontal field of view."""
    r, u, f = cam_axes(pos, look_at, up)
    t = math.tan(math.radians(fov_deg) / 2)
    x = (2 * (np.arange(w) + 0.5) / w - 1) * t
    y = (1 - 2 * (np.arange(h) + 0.5) / h) * t * h / w
    d = f + x[None, :, None] * r + y[:, None, None] * u
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def project(pos, look_at, fov_deg, w, h, p, up=(0.0, 0.0, 1.0)):
    """(column, row) [px] of world point p, pixel centres at integers."""
    r, u, f = cam_axes(pos, look_at, up)
    q = np.subtract(p, pos)
    x, y = q @ r / (q @ f), q @ u / (q @ f)
    t = math.tan(math.radians(fov_deg) / 2)
    return (x / t + 1) * w / 2 - 0.5, (1 - y * w / (h * t)) * h / 2 - 0.5


def hit_plane(pos, dirs, point, normal):
    """(…, 3) intersections of rays pos + t·dirs with a plane, and t."""
    n = np.asarray(normal, float)
    t = (np.subtract(point, pos) @ n) / (dirs @ n)
    return np.asarray(pos, float) + t[..., None] * dirs, t
