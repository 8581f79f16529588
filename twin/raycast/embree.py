"""Embree caster: embreex's ``EmbreeScene.run`` called directly, on the twin's threads.

Notes
-----
embreex loops over rays in C with the GIL released, so the ray array is split across the
shared worker threads of :mod:`twin.executor` (2 on this machine: about 1.6–1.7× one
thread). Occlusion uses
``query="OCCLUDED"`` with ``dists`` = tfar, which returns 0 for a blocked ray and −1 for a
clear one (checked in tests/geometry/test_raycast.py). First hits use ``query="INTERSECT"``,
``output=1`` (primID, u, v, tfar). Embree's tnear is 0.

Float32 lives only inside this adapter: vertices and origins are re-centred on the mesh's
bounding-box centre before the cast to float32, so precision is relative to the set's size,
not to its distance from the world origin. Results come back as float64; normals are the
mesh's float64 face normals.

The shadow-ray queries (:meth:`EmbreeCaster.occluded_pairs`, :meth:`pair_visibility`,
:meth:`EmbreeCaster.occluded_segments`) build their float32 rays in C (twin/_native/rays.c:
offsets, re-centring and the float32 cast once per lamp and target, then one gather and
difference per pair) chunk by chunk inside the worker threads, straight before embreex
traverses them: a chunk of CHUNK_RAYS rays (400 kB of origins and directions, in buffers
each thread keeps) is still in the core's L2 cache when Embree reads it, and every stage
but embreex's own Python wrapper runs with the GIL released. The workers take chunks from
a shared position, the chunks shrinking toward the end (guided), so a core that another
process slows down simply takes fewer. Without the compiled module
(:func:`twin.raycast.base.compiled` None) the numpy reference path runs.
"""

from __future__ import annotations

import threading

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from twin import executor
from twin.geometry import Mesh
from twin.raycast import base
from twin.raycast.base import (
    FAR,
    Hits,
    RayCaster,
    as_rays,
    no_hits,
    segment_inputs,
    segment_rays,
)

#: rays below this count run on the calling thread (thread start-up costs more)
THREADED_MIN = 8192
#: rays per work item of the shadow-ray queries (embreex's call costs ~3 µs: ≥ 8k rays keep
#: that under 1%; 16k float32 rays, 400 kB, stay in L2 between building and traversal)
CHUNK_RAYS = 16384
#: the smallest chunk the threaded queries hand out at the end of a query
CHUNK_MIN = 2048


class EmbreeCaster(RayCaster):
    name = "embree"

    def __init__(self, mesh: Mesh, threads: int | None = None) -> None:
        """The set ``mesh`` in an Embree scene; queries run on up to ``threads`` of the
        shared worker threads (None: all of them, :func:`twin.executor.thread_count`)."""
        self.mesh = mesh
        self.threads = threads
        b = mesh.bounds
        self.center = 0.5 * (b[0] + b[1])
        self._scene = None
        if mesh.n_faces:
            self._scene = rtcore_scene.EmbreeScene()
            v = (mesh.vertices - self.center).astype(np.float32)
            TriangleMesh(self._scene, v, mesh.faces.astype(np.int32))
        self._local = threading.local()  # each thread's float32 ray buffers (_buffers)

    def _f32(self, origins, dirs, tfar):
        o, d, tf = as_rays(origins, dirs, tfar)
        o32 = np.ascontiguousarray(o - self.center, np.float32)
        d32 = np.ascontiguousarray(d, np.float32)
        t32 = np.ascontiguousarray(np.minimum(tf, FAR), np.float32)
        return o32, d32, t32

    def _lanes(self, n: int) -> int:
        """Threads for a query of n rays: 1 below THREADED_MIN."""
        return 1 if n < THREADED_MIN else executor.lanes(self.threads)

    def _split(self, fn, n: int) -> list:
        k = self._lanes(n)
        if k <= 1:
            return [fn(0, n)]
        edges = np.linspace(0, n, k + 1).astype(int)
        return list(executor.map_ordered(lambda ab: fn(int(ab[0]), int(ab[1])),
                                         zip(edges, edges[1:], strict=False), k))

    @property
    def raw_run(self):
        """embreex's ``EmbreeScene.run`` on this caster's scene (rays re-centred on
        :attr:`center`, float32), on the calling thread; None for an empty mesh. For callers
        that already run on their own threads and build float32 rays themselves (the
        renderer's compiled path)."""
        return None if self._scene is None else self._scene.run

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
        if base.compiled() is not None:
            self._segments_c(p, nrm, q, float(eps), out)
            return out

        def fn(a: int, b: int) -> None:
            o, d, tf = segment_rays(p[a:b], None if nrm is None else nrm[a:b], q[a:b], eps,
                                    self.center, np.float32)
            r = self._scene.run(o, d, dists=np.minimum(tf, FAR).astype(np.float32),
                                query="OCCLUDED")
            out[a:b] = (r == 0) & (tf > 0)

        k = self._lanes(n)
        if k <= 1:
            fn(0, n)
        else:
            step = max(THREADED_MIN // 2, -(-n // (4 * k)))
            list(executor.map_ordered(lambda a: fn(a, min(n, a + step)), range(0, n, step), k))
        return out

    def occluded_pairs(self, starts: np.ndarray, ends: np.ndarray, start_idx: np.ndarray,
                       end_idx: np.ndarray, eps: float = 0.0,
                       start_dirs: np.ndarray | None = None,
                       end_dirs: np.ndarray | None = None) -> np.ndarray:
        """(P,) True where a surface blocks the open segment between
        starts[start_idx] + ε·start_dirs[start_idx] and ends[end_idx] + ε·end_dirs[end_idx]
        [m] (``starts`` (S, 3), ``ends`` (E, 3); dirs None: that end is not moved).

        Each ray runs from its end (a target) o toward its start (a lamp) s as
        o + t·(s − o), 0 < t < 1, so no normalisation is needed. The ends are offset and
        re-centred once per point, not per pair; per pair the work is a float32 gather and a
        difference, on the worker threads (compiled; numpy when it is not built).
        """
        return self._pairs(starts, ends, start_idx, end_idx, eps, start_dirs, end_dirs, bool)

    def pair_visibility(self, starts: np.ndarray, ends: np.ndarray, start_idx: np.ndarray,
                        end_idx: np.ndarray, eps: float = 0.0,
                        start_dirs: np.ndarray | None = None,
                        end_dirs: np.ndarray | None = None) -> np.ndarray:
        """(P,) visibility [1] of the same segments as :meth:`occluded_pairs`: 0.0 blocked,
        1.0 clear (float64, written straight from Embree's answers)."""
        return self._pairs(starts, ends, start_idx, end_idx, eps, start_dirs, end_dirs,
                           np.float64)

    def _pairs(self, starts, ends, start_idx, end_idx, eps, start_dirs, end_dirs, kind):
        si = np.asarray(start_idx)
        ei = np.asarray(end_idx)
        n = len(si)
        if len(ei) != n:
            raise ValueError(f"{n} start indices but {len(ei)} end indices")
        s = _points(starts, "starts")
        e = _points(ends, "ends")
        sd = None if start_dirs is None else _points(start_dirs, "start_dirs", s.shape)
        ed = None if end_dirs is None else _points(end_dirs, "end_dirs", e.shape)
        if self._scene is None or n == 0:
            return np.zeros(n, bool) if kind is bool else np.ones(n)
        C = base.compiled()
        if C is None:
            blocked = self._pairs_numpy(s if sd is None else s + eps * sd,
                                        e if ed is None else e + eps * ed, si, ei)
            return blocked if kind is bool else np.where(blocked, 0.0, 1.0)
        # offset and re-centred in float64, then float32, once per point: the segment ends
        # are exact to 1 float32 ulp of the set's size, as Embree's own arithmetic is
        c = np.ascontiguousarray(self.center, np.float64)
        s32, e32 = _padded(len(s)), _padded(len(e))
        C.recenter(s, sd, float(eps), c, s32)
        C.recenter(e, ed, float(eps), c, e32)
        si = np.ascontiguousarray(si, np.int64)
        ei = np.ascontiguousarray(ei, np.int64)
        one = self._ones(min(n, CHUNK_RAYS))
        run = self._scene.run
        out = np.empty(n, kind)
        finish = C.blocked if kind is bool else C.visible
        args = (None,) if kind is bool else ()

        def work(a: int, b: int, bufs) -> None:
            m = b - a
            o, d = bufs[0][:m], bufs[1][:m]
            C.pair_rays(s32, e32, si[a:b], ei[a:b], o, d)
            finish(run(o, d, dists=one[:m], query="OCCLUDED"), out[a:b], *args)

        self._chunks(n, work)
        return out

    def _pairs_numpy(self, starts, ends, si, ei) -> np.ndarray:
        """The numpy reference of :meth:`occluded_pairs` (ends already offset): pairs grouped
        by start, one float32 gather and one difference per column."""
        n = len(si)
        out = np.zeros(n, bool)
        order = None
        if n > 1 and np.any(si[1:] < si[:-1]):
            order = np.argsort(si, kind="stable")
            si, ei = si[order], ei[order]
        if len(si) and (si.min() < 0 or si.max() >= len(starts)):
            raise IndexError(f"start index out of [0, {len(starts)})")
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

        list(executor.map_ordered(fn, items, self._lanes(n)))
        if order is None:
            return res
        out[order] = res
        return out

    def _chunks(self, n: int, work) -> None:
        """Run ``work(a, b, buffers)`` over [0, n) in chunks of at most CHUNK_RAYS rays: on
        the calling thread for small n or one thread, else on the pool's workers, which take
        chunks from a shared position (guided: chunks shrink toward CHUNK_MIN as the rest
        shrinks, so both cores finish together even when another process slows one). Each
        thread keeps its float32 ray buffers from call to call (:meth:`_buffers`)."""
        k = self._lanes(n)
        if k <= 1:
            bufs = self._buffers()
            for a in range(0, n, CHUNK_RAYS):
                work(a, min(n, a + CHUNK_RAYS), bufs)
            return
        lock = threading.Lock()
        pos = [0]
        share = 2 * k

        def take() -> tuple[int, int]:
            with lock:
                a = pos[0]
                m = min(CHUNK_RAYS, max(CHUNK_MIN, (n - a) // share))
                b = pos[0] = min(n, a + m)
            return a, b

        def worker() -> None:
            bufs = self._buffers()
            while True:
                a, b = take()
                if a >= b:
                    return
                work(a, b, bufs)

        executor.run_lanes(worker, k)

    def _segments_c(self, p, nrm, q, eps: float, out: np.ndarray) -> None:
        """occluded_segments on the compiled ray builder (rays.c segment_rays)."""
        C = base.compiled()
        p, nrm, q = segment_inputs(p, nrm, q)
        c = np.ascontiguousarray(self.center, np.float64)
        far = float(FAR)
        run = self._scene.run
        one_end = len(q) == 1

        def work(a: int, b: int, bufs) -> None:
            m = b - a
            o, d, tf, t32 = bufs[0][:m], bufs[1][:m], bufs[2][:m], bufs[3][:m]
            C.segment_rays(p[a:b], None if nrm is None else nrm[a:b], q if one_end else q[a:b],
                           eps, c, o, d, tf, t32, far)
            C.blocked(run(o, d, dists=t32, query="OCCLUDED"), out[a:b], tf)

        self._chunks(len(p), work)

    def _buffers(self) -> tuple[np.ndarray, ...]:
        """This thread's ray buffers for one chunk, kept between calls: (CHUNK_RAYS, 3)
        float32 origins and directions, (CHUNK_RAYS,) float64 and float32 tfar. Memory that
        is already mapped and in the core's cache, not fresh pages each query (a page fault
        costs ~2 µs on this VM: more than building the rays in it)."""
        bufs = getattr(self._local, "bufs", None)
        if bufs is None:
            bufs = self._local.bufs = (np.empty((CHUNK_RAYS, 3), np.float32),
                                       np.empty((CHUNK_RAYS, 3), np.float32),
                                       np.empty(CHUNK_RAYS), np.empty(CHUNK_RAYS, np.float32))
        return bufs

    def _ones(self, n: int) -> np.ndarray:
        """A cached float32 array of ones (tfar of the pair rays), at least n long."""
        one = getattr(self, "_one", None)
        if one is None or len(one) < n:
            one = self._one = np.ones(max(n, 1), np.float32)
        return one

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


def _points(a: np.ndarray, what: str, shape: tuple | None = None) -> np.ndarray:
    """``a`` as a C-contiguous float64 (N, 3) array (ValueError naming ``what``)."""
    x = np.ascontiguousarray(a, np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or (shape is not None and x.shape != shape):
        raise ValueError(f"{what} of shape {x.shape}: expected {shape or '(N, 3)'}")
    return x


def _padded(n: int) -> np.ndarray:
    """A float32 buffer of n points (3 n floats) and one zero float after them, so the
    ray builder reads every row with one 4-float load (twin/_native/rays.c pair_rays)."""
    buf = np.empty(3 * n + 1, np.float32)
    buf[-1] = 0.0
    return buf
