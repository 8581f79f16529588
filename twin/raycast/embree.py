"""Embree caster: embreex's ``EmbreeScene.run`` called directly, on two threads.

Notes
-----
embreex loops over rays in C with the GIL released, so the ray array is split across a
thread pool (2 workers on this machine: about 1.6–1.7× one thread). Occlusion uses
``query="OCCLUDED"`` with ``dists`` = tfar, which returns 0 for a blocked ray and −1 for a
clear one (checked in tests/geometry/test_raycast.py). First hits use ``query="INTERSECT"``,
``output=1`` (primID, u, v, tfar). Embree's tnear is 0.

Float32 lives only inside this adapter: vertices and origins are re-centred on the mesh's
bounding-box centre before the cast to float32, so precision is relative to the set's size,
not to its distance from the world origin. Results come back as float64; normals are the
mesh's float64 face normals.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from twin.geometry import Mesh
from twin.raycast.base import Hits, RayCaster, as_rays, no_hits, segment_rays

#: rays below this count run on the calling thread (thread start-up costs more)
THREADED_MIN = 8192
#: rays per work item of the threaded pair queries
CHUNK_RAYS = 16384
#: worker threads (embreex releases the GIL)
THREADS = max(1, min(2, os.cpu_count() or 1))
#: Embree's "no limit" distance
FAR = np.float32(1e30)


class EmbreeCaster(RayCaster):
    name = "embree"

    def __init__(self, mesh: Mesh, threads: int = THREADS) -> None:
        self.mesh = mesh
        self.threads = threads
        b = mesh.bounds
        self.center = 0.5 * (b[0] + b[1])
        self._scene = None
        if mesh.n_faces:
            self._scene = rtcore_scene.EmbreeScene()
            v = (mesh.vertices - self.center).astype(np.float32)
            TriangleMesh(self._scene, v, mesh.faces.astype(np.int32))
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def _f32(self, origins, dirs, tfar):
        o, d, tf = as_rays(origins, dirs, tfar)
        o32 = np.ascontiguousarray(o - self.center, np.float32)
        d32 = np.ascontiguousarray(d, np.float32)
        t32 = np.ascontiguousarray(np.minimum(tf, FAR), np.float32)
        return o32, d32, t32

    def _split(self, fn, n: int) -> list:
        if self._pool is None or n < THREADED_MIN:
            return [fn(0, n)]
        edges = np.linspace(0, n, self.threads + 1).astype(int)
        futures = [self._pool.submit(fn, int(a), int(b)) for a, b in zip(edges, edges[1:],
                                                                         strict=False)]
        return [f.result() for f in futures]

    def raw_occluded(self, o32: np.ndarray, d32: np.ndarray, t32: np.ndarray) -> np.ndarray:
        """embreex's own answer on float32 arrays (0 blocked, −1 clear), threaded."""
        def fn(a, b):
            return self._scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="OCCLUDED")
        return np.concatenate(self._split(fn, len(o32)))

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, tfar: np.ndarray) -> np.ndarray:
        o32, d32, t32 = self._f32(origins, dirs, tfar)
        if self._scene is None or len(o32) == 0:
            return np.zeros(len(o32), bool)
        return self.raw_occluded(o32, d32, t32) == 0

    def occluded_segments(self, points: np.ndarray, normals: np.ndarray | None,
                          ends: np.ndarray, eps: float) -> np.ndarray:
        """(P,) True where a surface blocks the offset segment from each point to its end
        (:func:`twin.raycast.base.segment_rays`); rays are built chunk by chunk on the
        worker threads, so building them overlaps Embree's traversal."""
        p = np.asarray(points, np.float64)
        q = np.asarray(ends, np.float64)
        nrm = None if normals is None else np.asarray(normals, np.float64)
        n = len(p)
        out = np.zeros(n, bool)
        if self._scene is None or n == 0:
            return out

        def fn(a: int, b: int) -> None:
            o, d, tf = segment_rays(p[a:b], None if nrm is None else nrm[a:b], q[a:b], eps,
                                    self.center, np.float32)
            r = self._scene.run(o, d, dists=np.minimum(tf, FAR).astype(np.float32),
                                query="OCCLUDED")
            out[a:b] = (r == 0) & (tf > 0)

        if self._pool is None or n < THREADED_MIN:
            fn(0, n)
        else:
            step = max(THREADED_MIN // 2, -(-n // (4 * self.threads)))
            list(self._pool.map(lambda a: fn(a, min(n, a + step)), range(0, n, step)))
        return out

    def occluded_pairs(self, starts: np.ndarray, ends: np.ndarray, start_idx: np.ndarray,
                       end_idx: np.ndarray) -> np.ndarray:
        """(P,) True where a surface blocks the open segment starts[start_idx] ↔
        ends[end_idx] [m] (both already offset by the caller).

        Pairs are grouped by start (a lamp); each ray runs from its end (a target) o toward
        the start s as o + t·(s − o), 0 < t < 1, so no normalisation is needed, and per pair
        the work is one float32 gather and one difference, on the worker threads.
        """
        si = np.asarray(start_idx)
        ei = np.asarray(end_idx)
        n = len(si)
        out = np.zeros(n, bool)
        if self._scene is None or n == 0:
            return out
        order = None
        if n > 1 and np.any(si[1:] < si[:-1]):
            order = np.argsort(si, kind="stable")
            si, ei = si[order], ei[order]
        # re-centred in float64, then float32: the segment ends are exact to 1 float32 ulp of
        # the set's size, as Embree's own arithmetic is; the offsets are ~170 ulps
        s32 = (np.asarray(starts, np.float64) - self.center).astype(np.float32)
        e32 = (np.asarray(ends, np.float64) - self.center).astype(np.float32)
        one = np.ones(min(n, CHUNK_RAYS), np.float32)
        edges = np.searchsorted(si, np.arange(len(s32) + 1))
        items = [(k, a, min(b, a + CHUNK_RAYS)) for k, (a0, b) in
                 enumerate(zip(edges[:-1], edges[1:], strict=True)) for a in range(a0, b,
                                                                                   CHUNK_RAYS)]
        res = np.zeros(n, bool)

        def fn(item: tuple[int, int, int]) -> None:
            k, a, b = item
            o = np.take(e32, ei[a:b], axis=0)  # np.take: ~3× faster than fancy indexing
            d = np.empty_like(o)
            for c in range(3):  # long 1-D loops, not (N, 3) broadcasts
                np.subtract(s32[k, c], o[:, c], out=d[:, c])
            res[a:b] = self._scene.run(o, d, dists=one[:b - a], query="OCCLUDED") == 0

        if self._pool is None or n < THREADED_MIN:
            for item in items:
                fn(item)
        else:
            list(self._pool.map(fn, items))
        if order is None:
            return res
        out[order] = res
        return out

    def intersect(self, origins: np.ndarray, dirs: np.ndarray,
                  tfar: np.ndarray | None = None) -> Hits:
        o32, d32, t32 = self._f32(origins, dirs, tfar)
        n = len(o32)
        if self._scene is None or n == 0:
            return no_hits(n)

        def fn(a, b):
            return self._scene.run(o32[a:b], d32[a:b], dists=t32[a:b], query="INTERSECT",
                                   output=1)
        parts = self._split(fn, n)
        face = np.concatenate([p["primID"] for p in parts]).astype(np.int64)
        hit = face >= 0
        t = np.where(hit, np.concatenate([p["tfar"] for p in parts]).astype(np.float64), np.inf)
        bary = np.column_stack([np.concatenate([p["u"] for p in parts]),
                                np.concatenate([p["v"] for p in parts])]).astype(np.float64)
        bary[~hit] = 0.0
        face = np.where(hit, face, -1)
        # np.take: numpy keeps the GIL through 2-D fancy indexing, not through take
        normal = np.where(hit[:, None],
                          np.take(self.mesh.face_normals, np.maximum(face, 0), axis=0), 0.0)
        return Hits(t, face, bary, normal)
