"""A pinhole camera: primary rays per pixel, and the projection of world points to pixels.

Notes
-----
The camera sits at ``position`` [m] looking at ``look_at`` [m]; f = unit(look_at − position)
is the forward axis, r = unit(f × up) the image's right, u = r × f the image's up. The field
of view ``fov`` [rad] is the *horizontal* one (as Radiance's ``-vh``); the vertical one
follows from the aspect ratio: tan(fov_v/2) = tan(fov/2) · H/W. Pixel (row i, column j),
rows counted from the top, has its centre at the image-plane coordinates

    x = (2 (j + ½)/W − 1) tan(fov/2),    y = (1 − 2 (i + ½)/H) tan(fov/2) · H/W

and its ray direction is unit(f + x r + y u). A world point p projects to
x = (p − c)·r / (p − c)·f, y = (p − c)·u / (p − c)·f, hence to column
j = (x / tan(fov/2) + 1) W/2 − ½ and row i = (1 − y W/(H tan(fov/2))) H/2 − ½.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin import native
from twin.direct import PACKED_K
from twin.vec import unit

#: the renderer's compiled passes (twin/_native/shade.c), or None: numpy
_C = native.load("shade", packed_k=PACKED_K)

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    ``position`` and ``look_at`` [m]; ``up`` the world direction that is up in the image;
    ``fov`` horizontal field of view [rad] in (0, π); ``width``, ``height`` [px];
    ``white_cd_m2`` the luminance [cd/m²] shown as white (None: chosen from the image, see
    :func:`twin.render.tonemap.auto_white`); ``tone`` "linear" or "reinhard"
    (:mod:`twin.render.tonemap`).
    """

    name: str
    position: Vec3
    look_at: Vec3
    up: Vec3 = (0.0, 0.0, 1.0)
    fov: float = math.radians(60.0)
    width: int = 640
    height: int = 360
    white_cd_m2: float | None = 100.0
    tone: str = "linear"

    def __post_init__(self) -> None:
        if not 0.0 < self.fov < math.pi:
            raise ValueError("fov must lie in (0, π)")
        if self.width < 1 or self.height < 1:
            raise ValueError("width and height must be >= 1")
        f = np.asarray(self.look_at, float) - np.asarray(self.position, float)
        if not np.any(f):
            raise ValueError("look_at must differ from position")
        if np.linalg.norm(np.cross(f, np.asarray(self.up, float))) <= 1e-12 * np.linalg.norm(f):
            raise ValueError("up must not be parallel to the viewing direction")

    def axes(self) -> np.ndarray:
        """Rows r (image right), u (image up), f (forward): unit vectors (3, 3)."""
        f = unit(np.asarray(self.look_at, float) - np.asarray(self.position, float))
        r = unit(np.cross(f, np.asarray(self.up, float)))
        u = np.cross(r, f)
        return np.stack([r, u, f])

    @property
    def tan_half(self) -> float:
        return math.tan(0.5 * self.fov)


def pixel_rays(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions (W·H, 3) of the rays through the pixel centres, row-major
    from the top left (antialiasing: render a camera of s·W × s·H and average s × s blocks).
    One C pass when twin/_native/shade.c is built, else per-component numpy outer sums; both
    evaluate the formulas of the module Notes in the same order (bit-identical results)."""
    w, h, t = cam.width, cam.height, cam.tan_half
    pos = np.asarray(cam.position, float)
    d = np.empty((h * w, 3))
    if _C is not None:  # one pass, the same formulas and order of operations
        e = np.zeros(0, np.float32)
        _C.camera_rays(0, w * h, w, h, t, np.ascontiguousarray(cam.axes()), pos,
                       np.zeros(3), e, e, d)
    else:
        x = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * t
        y = (1.0 - 2.0 * (np.arange(h) + 0.5) / h) * t * h / w
        r, u, f = cam.axes()
        # per component, as (h, w) outer sums: long 1-D loops instead of (h, w, 3) broadcasts
        comp = [np.add.outer(f[k] + y * u[k], x * r[k]).ravel() for k in range(3)]
        s = np.sqrt(comp[0] * comp[0] + comp[1] * comp[1] + comp[2] * comp[2])  # ≥ 1
        for k in range(3):
            np.divide(comp[k], s, out=d[:, k])
    o = np.empty_like(d)
    o[:] = pos
    return o, d


def project(cam: Camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (column j, row i) [px] of world ``points`` (N, 3) [m], and a mask of
    the points in front of the camera. Pixel centres are at integer coordinates."""
    p = np.asarray(points, float).reshape(-1, 3) - np.asarray(cam.position, float)
    r, u, f = cam.axes()
    z = p @ f
    front = z > 0
    zs = np.where(front, z, 1.0)
    x, y = (p @ r) / zs, (p @ u) / zs
    t = cam.tan_half
    j = (x / t + 1.0) * cam.width / 2.0 - 0.5
    i = (1.0 - y * cam.width / (cam.height * t)) * cam.height / 2.0 - 0.5
    return np.column_stack([j, i]), front
