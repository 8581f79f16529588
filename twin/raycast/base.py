"""The ray-caster interface, in the style of trimesh's ``ray`` package.

A caster is built once per :class:`twin.geometry.Mesh` and answers two queries on float64
arrays of N rays (origins (N, 3) [m], directions (N, 3)):

- :meth:`RayCaster.occluded` (origins, dirs, tfar) → (N,) bool: does any surface cross the
  open segment origin + t·dir, 0 < t < tfar? (Shadow rays: tfar just short of the lamp.)
- :meth:`RayCaster.intersect` (origins, dirs, tfar=None) → :class:`Hits`: the first surface
  along each ray, with distance t, face index, barycentrics and the face's unit normal
  (camera rays, bounce rays, stepping through gels).

Distances t are in units of |dir| (metres for unit directions). tnear is 0: callers offset
origins themselves (:mod:`twin.shadows` does, scale-aware). Every surface is hit from both
sides; materials decide what a back-face hit means.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from twin import native

if TYPE_CHECKING:
    from twin.geometry import Mesh


#: the compiled ray construction (twin/_native/rays.c), or None: numpy (the reference). The
#: Embree adapter reads this handle at call time too, so setting it to None switches both.
_C = native.load("rays")


def compiled() -> ModuleType | None:
    """The compiled ray builder (twin/_native/rays.c), or None: the numpy path builds rays."""
    return _C


#: Embree's "no limit" distance: tfar is capped here before the float32 cast
FAR = np.float32(1e30)


@dataclass(frozen=True)
class Hits:
    """First hits of N rays. ``t`` (N,) distance (inf: no hit); ``face`` (N,) face index
    (−1: no hit); ``bary`` (N, 2) barycentrics (u, v) with p = (1−u−v)·v0 + u·v1 + v·v2;
    ``normal`` (N, 3) the face's unit normal by winding (zeros: no hit) — not flipped toward
    the ray; flip it with ``np.sign(-dot(normal, dir))`` for the side that was hit."""

    t: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    normal: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.face >= 0

    def points(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(N, 3) hit points [m] (NaN rows for misses)."""
        t = np.where(self.hit, self.t, np.nan)
        return np.asarray(origins, float) + t[:, None] * np.asarray(dirs, float)


def no_hits(n: int) -> Hits:
    return Hits(np.full(n, np.inf), np.full(n, -1, np.int64), np.zeros((n, 2)),
                np.zeros((n, 3)))


class RayCaster(ABC):
    """Occlusion and first-hit queries against one mesh (see the module docstring)."""

    mesh: Mesh
    name: str = "caster"

    @abstractmethod
    def occluded(self, origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray) -> np.ndarray:
        """(N,) True where a surface crosses the segment 0 < t < tfar [units of |dir|]."""

    @abstractmethod
    def intersect(self, origins: np.ndarray, dirs: np.ndarray,
                  tfar: np.ndarray | None = None) -> Hits:
        """The first hit along each ray with 0 < t < tfar (tfar None: unbounded)."""


def as_rays(origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray | float | None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked float64 (N, 3), (N, 3), (N,) arrays (tfar None → inf)."""
    o = np.asarray(origins, np.float64).reshape(-1, 3)
    d = np.asarray(dirs, np.float64).reshape(-1, 3)
    if len(o) != len(d):
        raise ValueError(f"{len(o)} origins but {len(d)} directions")
    tf = np.full(len(o), np.inf) if tfar is None else \
        np.broadcast_to(np.asarray(tfar, np.float64), (len(o),)).copy()
    return o, d, tf


def segment_rays(points: np.ndarray, normals: np.ndarray | None, ends: np.ndarray, eps: float,
                 center: np.ndarray | None = None, dtype: type = np.float64,
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offset shadow rays from ``points`` (P, 3) toward ``ends`` (P, 3) [m]: origins, unit
    directions and tfar [m] (tfar ≤ 0 where a segment is shorter than its offsets).

    With ``normals`` the origin moves ε [m] off the receiver's surface on the end's side,
    p + ε·sign(n·(q − p))·n; without, ε along the segment. The ray stops ε short of q.
    Origins are given relative to ``center`` [m] when set; the arithmetic is float64 and the
    results are stored as ``dtype`` (the Embree adapter asks for float32). float32 goes
    through the compiled kernel when it is built (one pass, the same operations in the same
    order, so the same bits); otherwise, and for float64, column-wise numpy loops (long inner
    loops instead of (P, 3) broadcasts with an inner length of 3).
    """
    if _C is not None and np.dtype(dtype) == np.float32:
        return segment_rays_f32(points, normals, ends, eps, center)
    p = np.asarray(points, np.float64)
    q = np.asarray(ends, np.float64)
    n_p = len(p)
    px, py, pz = p[:, 0], p[:, 1], p[:, 2]
    vx, vy, vz = q[:, 0] - px, q[:, 1] - py, q[:, 2] - pz
    o = np.empty((n_p, 3), dtype)
    d = np.empty((n_p, 3), dtype)
    if normals is None:
        length = np.sqrt(vx * vx + vy * vy + vz * vz)
        inv = 1.0 / np.where(length > 0, length, 1.0)
        vx *= inv
        vy *= inv
        vz *= inv
        sx, sy, sz = eps * vx, eps * vy, eps * vz
        tfar = length - 2.0 * eps
    else:
        nr = np.asarray(normals, np.float64)
        nx, ny, nz = nr[:, 0], nr[:, 1], nr[:, 2]
        s = np.where(nx * vx + ny * vy + nz * vz >= 0, eps, -eps)
        sx, sy, sz = s * nx, s * ny, s * nz
        vx -= sx
        vy -= sy
        vz -= sz
        length = np.sqrt(vx * vx + vy * vy + vz * vz)
        inv = 1.0 / np.where(length > 0, length, 1.0)
        vx *= inv
        vy *= inv
        vz *= inv
        tfar = length - eps
    c = np.zeros(3) if center is None else np.asarray(center, np.float64)
    o[:, 0] = px + (sx - c[0])
    o[:, 1] = py + (sy - c[1])
    o[:, 2] = pz + (sz - c[2])
    d[:, 0], d[:, 1], d[:, 2] = vx, vy, vz
    return o, d, tfar


def segment_inputs(points: np.ndarray, normals: np.ndarray | None, ends: np.ndarray,
                   ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """``points`` (P, 3), ``normals`` (P, 3) or None and ``ends`` (P, 3) — or one point
    broadcast to every row (``np.broadcast_to``), returned as (1, 3), not copied — as the
    C-contiguous float64 arrays the compiled ray builder reads (ValueError naming the array
    whose shape is wrong)."""
    p = np.ascontiguousarray(points, np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points of shape {p.shape}: expected (P, 3)")
    q = np.asarray(ends, np.float64)
    if q.ndim == 2 and len(q) > 1 and q.strides[0] == 0:
        q = q[:1]  # one end broadcast to every point
    q = np.ascontiguousarray(q)
    if q.ndim != 2 or q.shape[1] != 3 or len(q) not in (1, len(p)):
        raise ValueError(f"ends of shape {q.shape} for {len(p)} points")
    nr = None
    if normals is not None:
        nr = np.ascontiguousarray(normals, np.float64)
        if nr.shape != p.shape:
            raise ValueError(f"normals of shape {nr.shape} for points of shape {p.shape}")
    return p, nr, q


def segment_rays_f32(points: np.ndarray, normals: np.ndarray | None, ends: np.ndarray,
                     eps: float, center: np.ndarray | None = None,
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`segment_rays` with float32 rays from the compiled kernel (``_C`` must be
    set): origins, directions and tfar [m] (float64). ``ends`` may be one point broadcast
    to every row (``np.broadcast_to``): it is not copied."""
    p, nr, q = segment_inputs(points, normals, ends)
    c = np.zeros(3) if center is None else np.ascontiguousarray(center, np.float64)
    if c.shape != (3,):
        raise ValueError(f"center of shape {c.shape}: expected (3,)")
    n = len(p)
    o = np.empty((n, 3), np.float32)
    d = np.empty((n, 3), np.float32)
    tf = np.empty(n)
    _C.segment_rays(p, nr, q, float(eps), c, o, d, tf, None, float(FAR))
    return o, d, tf
