"""A slow, obvious reference caster: Möller–Trumbore on every (ray, triangle) pair in numpy.

Notes
-----
For a ray o + t d and a triangle (v0, v1, v2) with e1 = v1 − v0, e2 = v2 − v0:
p = d × e2, det = e1·p (|det| ≈ 0: ray parallel to the plane, no hit), s = o − v0,
u = s·p / det, q = s × e1, v = d·q / det, t = e2·q / det; a hit when u ≥ 0, v ≥ 0,
u + v ≤ 1 and 0 < t < tfar. Float64 throughout; O(N·F) work in chunks.

References
----------
T. Möller, B. Trumbore, "Fast, minimum storage ray-triangle intersection",
J. Graphics Tools 2(1), 1997.
"""

from __future__ import annotations

import numpy as np

from twin.geometry import Mesh
from twin.raycast.base import Hits, RayCaster, as_rays, no_hits
from twin.tolerances import BARY_SLACK, PARALLEL_REL

#: (rays × triangles) per chunk
CHUNK_PAIRS = 1 << 20


class NumpyCaster(RayCaster):
    name = "numpy"

    def __init__(self, mesh: Mesh) -> None:
        self.mesh = mesh
        tri = mesh.triangles
        self._v0 = tri[:, 0]
        self._e1 = tri[:, 1] - tri[:, 0]
        self._e2 = tri[:, 2] - tri[:, 0]
        self._scale = np.linalg.norm(self._e1, axis=1) * np.linalg.norm(self._e2, axis=1)

    def _first(self, o: np.ndarray, d: np.ndarray, tf: np.ndarray,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        e1, e2, v0 = self._e1[None], self._e2[None], self._v0[None]
        dd = d[:, None, :]
        p = np.cross(dd, e2)
        det = np.sum(e1 * p, axis=-1)
        ok = np.abs(det) > PARALLEL_REL * self._scale[None] * np.linalg.norm(d, axis=1)[:, None]
        inv = 1.0 / np.where(ok, det, 1.0)
        s = o[:, None, :] - v0
        u = np.sum(s * p, axis=-1) * inv
        q = np.cross(s, e1)
        v = np.sum(dd * q, axis=-1) * inv
        t = np.sum(e2 * q, axis=-1) * inv
        ok &= (u >= -BARY_SLACK) & (v >= -BARY_SLACK) & (u + v <= 1.0 + BARY_SLACK)
        ok &= (t > 0.0) & (t < tf[:, None])
        t = np.where(ok, t, np.inf)
        j = np.argmin(t, axis=1)
        r = np.arange(len(o))
        tbest = t[r, j]
        face = np.where(np.isfinite(tbest), j, -1)
        return tbest, face, u[r, j], v[r, j]

    def _run(self, origins, dirs, tfar):
        o, d, tf = as_rays(origins, dirs, tfar)
        n, nf = len(o), self.mesh.n_faces
        if n == 0 or nf == 0:
            return no_hits(n)
        step = max(1, CHUNK_PAIRS // nf)
        t = np.full(n, np.inf)
        face = np.full(n, -1, np.int64)
        bary = np.zeros((n, 2))
        for s in range(0, n, step):
            e = min(n, s + step)
            t[s:e], face[s:e], bary[s:e, 0], bary[s:e, 1] = self._first(o[s:e], d[s:e], tf[s:e])
        hit = face >= 0
        bary[~hit] = 0.0
        normal = np.where(hit[:, None], self.mesh.face_normals[np.maximum(face, 0)], 0.0)
        return Hits(t, face, bary, normal)

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray) -> np.ndarray:
        return self._run(origins, dirs, tfar).hit

    def intersect(self, origins: np.ndarray, dirs: np.ndarray,
                  tfar: np.ndarray | None = None) -> Hits:
        return self._run(origins, dirs, tfar)
