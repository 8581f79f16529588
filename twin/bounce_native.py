"""The bounce gather on the compiled path kernels (twin/_native/bounce.c), which trace
their rays in Embree themselves (twin/_native/embree_direct.h): the same estimator, random
numbers and statistics as the numpy reference in :mod:`twin.bounce` (both run
tests/geometry/test_bounce_exact.py).

Notes
-----
The receivers are walked in groups of whole receivers (:func:`receiver_groups`), each group
from its first bounce to its last on one worker thread, with no wait between bounces: every
decision of a receiver (Russian roulette's switch included) depends on its own paths only,
so a group never waits for another, and its paths' state stays in the core's cache. When the
receivers are too few to share out (a point with many paths), the groups run one after
another and each bounce's blocks of paths are shared over the threads instead. Either way
the numbers are the same bits.

Per bounce of a group, each a C pass with the GIL released: the alive paths traced and
their vertices written (``trace``: each path's float32 ray in a 16-ray Embree packet, the
hit point, the side's normal, the face's code); the vertices' direct light (``nee_trace``:
the Warn light of every lamp from warn_kernel.h and each lit pair's shadow ray, traced in
packets, the clear pairs' light added); its accumulation per path and per receiver
(``gather``); the group's statistics and Russian roulette's switch per receiver
(``stats``); and each path's next segment with its random numbers from its own stream
(``onward``). The Embree scene is built once per set and kept (:func:`direct_scene`,
:func:`twin.setcache.for_set`), from the same float32 vertices as the embreex caster's.
With :data:`DIRECT` off, or no libembree4 to bind, the rays go through embreex instead
(``cast_rays``, embreex INTERSECT, ``meet``; ``nee``, embreex OCCLUDED, ``shade``): the same
rays, the same answers, the same bits. benchmarks/bounce.py compares the rays per second
with raw embreex and with raw Embree from C on the same rays.
"""

from __future__ import annotations

import gc
import glob
import os
import threading
from contextlib import contextmanager
from types import ModuleType

import numpy as np

from twin import executor, native
from twin.direct import LUMA, LampPack
from twin.geometry import Mesh
from twin.paths import (
    MAX_BOUNCES,
    MIN_BOUNCES,
    BounceResult,
    Paths,
    decay_bound,
    direct_rgb,
    result_of,
    start_paths,
    tail_bound,
)
from twin.raycast.base import FAR
from twin.setcache import for_set
from twin.shadows import Occluders
from twin.tolerances import PATH_CUTOFF

#: the compiled path kernels, or None (not built, or LAMPRIG_NATIVE=off; tests set it)
_C = native.load("bounce")
#: paths per work item of a bounce (their rays, vertices and shadow rays stay in cache)
PATH_BLOCK = 8192
#: the fewest paths of a block when a bounce's paths are shared out over the threads
MIN_BLOCK = 1024
#: the longest scratch array a thread keeps between calls [rows]: the vertex store holds
#: 92 bytes a path, 48 MB at 2^19 paths (a gather of more paths maps its store afresh, as
#: it maps its paths' own 120 bytes each)
KEPT_ROWS = 1 << 19
#: shadow rays per work item of :func:`vertex_light` (as the caster's CHUNK_RAYS: built,
#: traversed and consumed while in the core's L2 cache)
SHADOW_BLOCK = 16384


#: trace the gather's rays in Embree from the C passes (twin/_native/embree_direct.h, bound
#: to the libembree4 embreex loads) instead of through embreex's ``run``: the same rays, the
#: same answers, without a Python call and a float32 array between building a ray and using
#: its answer. False: through embreex (benchmarks/bounce.py records the rays that way).
DIRECT = True
_opened: bool | None = None  # embree_open's outcome, once per process
_open_lock = threading.Lock()


def embree_library() -> str | None:
    """The libembree4 shared library embreex has loaded into this process (from
    /proc/self/maps), else the one its wheel ships beside it, else None."""
    try:
        import embreex.rtcore_scene  # noqa: F401  (loads the library)
    except ImportError:
        return None
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1] if line.strip() else ""
                if "libembree4" in os.path.basename(path) and os.path.exists(path):
                    return path
    except OSError:
        pass
    import embreex
    here = os.path.dirname(embreex.__file__)
    found = sorted(glob.glob(os.path.join(here, "..", "embreex.libs", "libembree4*.so*")))
    return found[0] if found else None


def _embree_ready() -> bool:
    """Whether Embree is bound for the C passes (tried once per process)."""
    global _opened
    with _open_lock:
        if _opened is None:
            path = embree_library()
            try:
                _opened = bool(path) and _C.embree_open(path) is None
            except OSError:
                _opened = False
        return _opened


def direct_scene(caster):
    """The Embree scene of ``caster``'s set for the C passes (built once per set and kept,
    with the caster's float32 re-centred vertices, as embreex's), or None: trace through
    embreex (DIRECT off, the library not found, not an Embree caster)."""
    mesh, center = getattr(caster, "mesh", None), getattr(caster, "center", None)
    if not (DIRECT and _C is not None and usable(caster) and mesh is not None
            and center is not None and mesh.n_faces and _embree_ready()):
        return None
    c = np.asarray(center, np.float64)

    def build():
        v = np.ascontiguousarray((mesh.vertices - c).astype(np.float32))
        return _C.embree_scene(v, np.ascontiguousarray(mesh.faces, np.int32))

    return for_set(mesh, ("bounce-embree", c.tobytes()), build)


def compiled() -> ModuleType | None:
    """The compiled path kernels, or None: :mod:`twin.bounce` runs its numpy gather."""
    return _C


def usable(caster) -> bool:
    """Whether the compiled gather can run on ``caster`` (an Embree caster, kernels built)."""
    return _C is not None and getattr(caster, "raw_run", None) is not None


class Faces:
    """The per-face tables of a set, contiguous for the kernels."""

    def __init__(self, mesh: Mesh) -> None:
        self.normals = np.ascontiguousarray(mesh.face_normals, np.float64)
        self.two = np.ascontiguousarray(mesh.face_two_sided, np.uint8)
        self.refl = np.ascontiguousarray(mesh.face_reflectance, np.float64)
        self.trans = np.ascontiguousarray(mesh.face_transmittance, np.float64)


_FIELDS = ("idx", "x", "ns", "code", "e", "alive")
#: (dtype, width) of each field of the vertex store
_KINDS = {"idx": (np.int64, 0), "x": (np.float64, 3), "ns": (np.float64, 3),
          "code": (np.int32, 0), "e": (np.float64, 3), "alive": (np.int64, 0)}
_local = threading.local()


def scratch(name: str, n: int, dtype, width: int = 0) -> np.ndarray:
    """A C-contiguous array of n (× width) items kept by the calling thread between calls
    (memory already mapped: a fresh page costs more here than the work done in it); above
    KEPT_ROWS a fresh one, not kept."""
    if n > KEPT_ROWS:
        return np.empty((n, width) if width else (n,), dtype)
    cache = getattr(_local, "arrays", None)
    if cache is None:
        cache = _local.arrays = {}
    have = cache.get(name)
    shape = (n, width) if width else (n,)
    if have is None or len(have) < n or have.dtype != np.dtype(dtype):
        have = cache[name] = np.empty((max(n, 1), width) if width else (max(n, 1),), dtype)
    return have[:n] if not width else have[:n].reshape(shape)


class _Vertices:
    """The paths ``idx`` that met a surface at ``x``, the side's normal ``ns``, the face's
    ``code`` (bounce.c: meet) and the direct light there ``e`` [lx] (m, 3): views of the
    gather's store, rows a … a + m."""

    def __init__(self, store: dict, a: int, m: int) -> None:
        self.a = a
        for k in _FIELDS:
            setattr(self, k, store[k][a:a + m])


def _store(p: int) -> dict:
    """The calling thread's vertex store for p paths: one row per path, kept (see
    :func:`scratch`)."""
    return {k: scratch(f"store-{k}", p, *_KINDS[k]) for k in _FIELDS}


def intersect(caster, o32: np.ndarray, d32: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """embreex INTERSECT of float32 rays (re-centred on the caster's centre) on the calling
    thread: primID (int32, < 0 missed) and tfar (float32)."""
    r = caster.raw_run(o32, d32, query="INTERSECT", output=1)
    return (np.ascontiguousarray(r["primID"], np.int32),
            np.ascontiguousarray(r["tfar"], np.float32))


def _blocks(n: int) -> list[tuple[int, int]]:
    """n alive paths in blocks of at most PATH_BLOCK, as many blocks as a multiple of the
    threads (a bounce waits for its last block: the late bounces' few paths are shared out
    too), none under MIN_BLOCK unless n is."""
    lanes = executor.lanes()
    k = -(-n // PATH_BLOCK)
    k = min(-(-k // lanes) * lanes, max(1, n // MIN_BLOCK))
    size = max(1, -(-n // max(k, 1)))
    return [(a, min(n, a + size)) for a in range(0, n, size)]


class _Light:
    """Next-event estimation at path vertices: fused in C (:func:`_fused`) for an opaque set
    on Embree, else :func:`vertex_light`; the lamp tables contiguous once per gather."""

    def __init__(self, pack: LampPack, occ: Occluders, eps: float) -> None:
        self.pack, self.occ, self.eps = pack, occ, float(eps)
        self.run = getattr(occ.opaque, "raw_run", None)
        self.fused = not occ.empty and occ.clear is None and self.run is not None
        if self.fused:
            self.n = int(pack.n)
            self.packed = np.ascontiguousarray(pack.packed, np.float64)
            self.pos = np.ascontiguousarray(pack.pos, np.float64)
            self.output = np.ascontiguousarray(pack.output, np.float64)
            self.rgb = np.ascontiguousarray(pack.rgb, np.float64)
            self.center = np.ascontiguousarray(occ.opaque.center, np.float64)
            self.step = max(1, SHADOW_BLOCK // max(1, self.n))  # vertices per shadow block
            self.scene = direct_scene(occ.opaque)

    def __call__(self, x: np.ndarray, ns: np.ndarray, out: np.ndarray) -> None:
        """out (M, 3) [lx]: the direct light at vertices x, ns (views of the store)."""
        if not self.fused or len(x) == 0:
            vertex_light(x, ns, self.pack, self.occ, self.eps, out)
            return
        if self.scene is not None:  # each lit pair's shadow ray traced as it is built
            _C.nee_trace(self.scene, x, ns, self.packed, self.n, self.pos, self.output,
                         self.rgb, 0, len(x), self.eps, self.center, float(FAR), out)
            return
        for a in range(0, len(x), self.step):
            self._fused(x, ns, a, min(len(x), a + self.step), out)

    def _fused(self, x: np.ndarray, ns: np.ndarray, a: int, b: int, out: np.ndarray) -> None:
        """Vertices a … b − 1: the Warn light and the lit pairs' shadow rays in one C pass,
        embreex OCCLUDED, the clear pairs' light added in C (the rays still in cache)."""
        k = (b - a) * self.n
        o32, d32 = scratch("s-o32", k, np.float32, 3), scratch("s-d32", k, np.float32, 3)
        t32, tf = scratch("s-t32", k, np.float32), scratch("s-tf", k, np.float64)
        vi, li = scratch("s-vi", k, np.int32), scratch("s-li", k, np.int32)
        ev = scratch("s-ev", k, np.float64)
        n = _C.nee(x, ns, self.packed, self.n, self.pos, self.output, a, b, self.eps,
                   self.center, float(FAR), out, o32, d32, t32, tf, vi, li, ev)
        if n:
            res = self.run(o32[:n], d32[:n], dists=t32[:n], query="OCCLUDED")
            _C.shade(vi, li, ev, np.ascontiguousarray(res, np.int32), tf, self.rgb, out, n)


def nee_fused(pack: LampPack, occ: Occluders) -> bool:
    """Whether the gather's next-event estimation runs fused in C for these lamps and
    occluders (an opaque set on Embree), else through :func:`vertex_light`."""
    return _C is not None and _Light(pack, occ, 0.0).fused


def _meet(paths: Paths, alive: np.ndarray, caster, faces: Faces, nee: _Light,
          store: dict, scene=None) -> list[_Vertices]:
    """Cast the alive paths, keep those that met a surface and their vertices' direct light
    ``e``: in blocks of paths on the worker threads (each block's rays built, traversed and
    consumed while in cache), the blocks in path order; ``scene`` (:func:`direct_scene`):
    traced in Embree from C, else through embreex."""
    center = np.ascontiguousarray(caster.center, np.float64)

    def work(ab: tuple[int, int]) -> _Vertices:
        a, b = ab
        al = alive[a:b]
        v = _Vertices(store, a, len(al))
        if scene is not None:
            n = _C.trace(scene, paths.o, paths.d, al, center, faces.normals, faces.two, v.idx,
                         v.x, v.ns, v.code)
        else:
            o32, d32 = scratch("o32", len(al), np.float32, 3), scratch("d32", len(al),
                                                                       np.float32, 3)
            _C.cast_rays(paths.o, paths.d, al, center, o32, d32)
            prim, tfar = intersect(caster, o32, d32)
            n = _C.meet(paths.o, paths.d, al, prim, tfar, faces.normals, faces.two, v.idx,
                        v.x, v.ns, v.code)
        v = _Vertices(store, a, n)
        nee(v.x, v.ns, v.e)
        return v

    return [v for v in executor.map_ordered(work, _blocks(len(alive))) if len(v.idx)]


def _onward(paths: Paths, blocks: list[_Vertices], faces: Faces, roulette: np.ndarray,
            eps: float, j: int) -> np.ndarray:
    """The next segment of every path at the vertices ``blocks`` (on the worker threads;
    ``roulette`` (n_r,) per receiver); the paths still alive, in order."""
    rr = np.ascontiguousarray(roulette, np.uint8)

    def work(v: _Vertices) -> np.ndarray:
        alive = v.alive
        n = _C.onward(v.idx, v.x, v.ns, v.code, faces.refl, faces.trans, rr, paths.state,
                      paths.sidx, j, float(eps), float(PATH_CUTOFF), paths.beta, paths.o,
                      paths.d, alive, paths.rcv)
        return alive[:n]

    parts = list(executor.map_ordered(work, blocks))
    out = scratch("alive-next", sum(len(a) for a in parts), np.int64)
    return np.concatenate(parts, out=out) if parts else out


def vertex_light(x: np.ndarray, ns: np.ndarray, pack: LampPack, occ: Occluders,
                 eps: float, out: np.ndarray | None = None) -> np.ndarray:
    """(M, 3) direct illuminance [lx] at path vertices: :func:`twin.paths.direct_rgb` (for
    an opaque set on Embree the gather runs it fused in C instead, :class:`_Light`)."""
    if out is None:
        out = np.zeros((len(x), 3))
    out[:] = direct_rgb(x, ns, pack, occ, eps) if len(x) else 0.0
    return out


@contextmanager
def _collector_paused():
    """Python's cyclic collector paused (the gather makes no cycles; its small objects would
    set off collections that walk the whole heap), restored as it was."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def gather(p: np.ndarray, nr: np.ndarray, pack: LampPack, mesh: Mesh, caster,
           occ: Occluders, eps: float, counts: np.ndarray, bounces: int | None,
           tolerance: float, seed: int, direct: np.ndarray | None, lookahead: bool,
           keys: np.ndarray) -> BounceResult:
    """:func:`twin.bounce.indirect` on the compiled kernels (``caster`` an Embree caster)."""
    with _collector_paused():
        return _gather(p, nr, pack, mesh, caster, occ, eps, counts, bounces, tolerance, seed,
                       direct, lookahead, keys)


def _gather(p, nr, pack, mesh, caster, occ, eps, counts, bounces, tolerance, seed, direct,
            lookahead, keys) -> BounceResult:
    paths = _contiguous(start_paths(p, nr, counts, eps, seed, keys, _first_rays))
    walk = _Walk(paths, pack, mesh, caster, occ, eps, bounces, tolerance, direct, lookahead)
    groups = receiver_groups(paths.counts, executor.lanes())
    if len(groups) >= GROUPS_PER_LANE * executor.lanes():
        parts = list(executor.map_ordered(walk.run, groups))  # each group on one thread
    else:  # too few receivers to share out: each bounce's blocks on every thread
        parts = [walk.run(g) for g in groups]
    return _merged(parts)


#: a work item of the gather holds whole receivers and about this many paths: its paths'
#: state (120 bytes each) and its vertex store (92) stay in the core's L2 cache between
#: bounces
GROUP_PATHS = 8192
#: the fewest work items per thread when the receivers are shared out (the last item's
#: wait is short), else a gather runs its items one after another, each bounce's blocks
#: on every thread
GROUPS_PER_LANE = 4


def receiver_groups(counts: np.ndarray, lanes: int) -> list[tuple[int, int]]:
    """Consecutive receivers ra … rb − 1 in groups of about GROUP_PATHS paths (fewer when
    that gives under GROUPS_PER_LANE groups per thread), every receiver in one group."""
    n_r = len(counts)
    total = int(np.sum(counts))
    size = max(1, min(GROUP_PATHS, -(-total // (GROUPS_PER_LANE * max(1, lanes)))))
    ends = np.searchsorted(np.cumsum(counts), np.arange(size, total, size), side="left") + 1
    bounds = np.unique(np.concatenate([[0], np.minimum(ends, n_r), [n_r]]))
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


class _Walk:
    """The bounces of a group of whole receivers (:meth:`run`): nothing in one group waits
    for another, since every decision of a receiver (Russian roulette's switch included)
    depends on its own paths only. The groups share the paths' arrays and two per-receiver
    arrays (``sums``, ``rr``) by disjoint rows."""

    def __init__(self, paths: Paths, pack: LampPack, mesh: Mesh, caster, occ: Occluders,
                 eps: float, bounces: int | None, tolerance: float,
                 direct: np.ndarray | None, lookahead: bool) -> None:
        n_r = len(paths.counts)
        self.paths, self.caster, self.eps, self.tolerance = paths, caster, eps, tolerance
        self.faces, self.nee, self.q = Faces(mesh), _Light(pack, occ, eps), decay_bound(mesh)
        self.scene = direct_scene(caster)
        self.auto, self.lookahead = bounces is None, lookahead
        self.kmax = MAX_BOUNCES if bounces is None else int(bounces)
        self.light0 = np.zeros(n_r) if direct is None else np.asarray(direct, float)
        self.per = np.maximum(paths.counts, 1).astype(np.float64)  # paths per receiver
        self.qq = np.ascontiguousarray(self.q / (1.0 - self.q))  # tail_bound's factor
        self.start = np.concatenate([[0], np.cumsum(paths.counts)]).astype(np.int64)
        self.sums = np.zeros((n_r, 3))  # this bounce's light per receiver
        self.rr = np.zeros(n_r, np.uint8)  # Russian roulette's switch per receiver
        self.traced = np.zeros_like(paths.acc) if lookahead and not self.auto else None

    def light(self, blocks: list[_Vertices], ra: int, rb: int,
              acc: np.ndarray | None = None) -> np.ndarray:
        """Add each vertex's light to its path's estimate (``acc``, default the paths') and
        return the (rb − ra, 3) sums of receivers ra … rb − 1 (their rows of ``sums``; one
        pass in path order)."""
        self.sums[ra:rb] = 0.0
        paths, faces = self.paths, self.faces
        for v in blocks:
            _C.gather(v.idx, paths.beta, v.code, faces.refl, v.e,
                      paths.acc if acc is None else acc, paths.rcv, self.sums)
        return self.sums[ra:rb]

    def run(self, group: tuple[int, int]) -> BounceResult:
        """Receivers ra … rb − 1 followed to the end: their result."""
        ra, rb = group
        paths, faces, eps = self.paths, self.faces, self.eps
        alive = paths.alive[self.start[ra]:self.start[rb]]
        store = _store(len(alive))
        per, light0, rr = self.per[ra:rb], self.light0[ra:rb], self.rr[ra:rb]
        gathered, tail = np.zeros((rb - ra, 3)), np.zeros((rb - ra, 3))
        done, v = 0, []
        for j in range(1, self.kmax + 1):
            v = _meet(paths, alive, self.caster, faces, self.nee, store, self.scene)
            if not v:
                tail[:] = 0.0
                break
            done = j
            # gathered += sums; tail bound; Russian roulette's switch (from bounce 2 on)
            _C.stats(self.light(v, ra, rb), per, self.qq, gathered, light0, LUMA,
                     float(self.tolerance), self.auto and MIN_BOUNCES <= j < self.kmax, rr,
                     tail)
            if j == self.kmax:
                break
            alive = _onward(paths, v, faces, self.rr, eps, j)
            if len(alive) == 0:
                tail[:] = 0.0
                break
        if self.lookahead and not self.auto and done == self.kmax > 0:
            tail = self.look(v, ra, rb, store)
        return self.result(ra, rb, done, tail, bool(rr.any()))

    def look(self, v: list[_Vertices], ra: int, rb: int, store: dict) -> np.ndarray:
        """The lookahead's bound for receivers ra … rb − 1: one more bounce from the
        vertices ``v``, traced but not gathered."""
        self.rr[ra:rb] = 0
        alive = _onward(self.paths, v, self.faces, self.rr, self.eps, self.kmax)
        if len(alive) == 0:
            return np.zeros((rb - ra, 3))
        w = _meet(self.paths, alive, self.caster, self.faces, self.nee, store, self.scene)
        t = self.light(w, ra, rb, self.traced) / self.per[ra:rb, None]
        return t + tail_bound(t, self.q)

    def result(self, ra: int, rb: int, done: int, tail: np.ndarray,
               roulette: bool) -> BounceResult:
        """:func:`twin.paths.result_of` of receivers ra … rb − 1 (their paths' rows: the
        same sums in the same order as over every receiver)."""
        pa, pb = self.start[ra], self.start[rb]
        p = self.paths
        sub = Paths(p.o[pa:pb], p.d[pa:pb], p.beta[pa:pb], p.acc[pa:pb], p.alive[pa:pb],
                    p.rcv[pa:pb] - ra, p.sidx[pa:pb], p.state[pa:pb], p.counts[ra:rb])
        return result_of(sub, rb - ra, done, tail, roulette)


def _merged(rs: list[BounceResult]) -> BounceResult:
    """One result of the groups' results, in receiver order."""
    def cat(k: str) -> np.ndarray:
        return np.concatenate([getattr(r, k) for r in rs])

    return BounceResult(cat("rgb"), cat("rgb_err"), cat("lux"), cat("lux_err"),
                        max(r.bounces for r in rs), max(r.samples for r in rs), cat("rgb_tail"),
                        any(r.roulette for r in rs), cat("counts"))


def _first_rays(p, nr, rcv, sidx, sob, shift, eps) -> tuple[np.ndarray, np.ndarray]:
    """The paths' first segments o, d (P, 3) in C (``rays`` of :func:`twin.paths.start_paths`)."""
    m = len(rcv)
    o, d = np.empty((m, 3)), np.empty((m, 3))
    p, nr, sob, shift = (np.ascontiguousarray(a, np.float64) for a in (p, nr, sob, shift))
    rcv, sidx = np.ascontiguousarray(rcv, np.int64), np.ascontiguousarray(sidx, np.int64)

    def work(ab: tuple[int, int]) -> None:
        a, b = ab
        _C.start_rays(p, nr, rcv[a:b], sidx[a:b], sob, shift, float(eps), o[a:b], d[a:b])

    for _ in executor.map_ordered(work, _blocks(m)):
        pass
    return o, d


def _contiguous(paths: Paths) -> Paths:
    """``paths`` with the arrays the kernels write C-contiguous and of their dtypes."""
    for k, dt in (("o", np.float64), ("d", np.float64), ("beta", np.float64),
                  ("acc", np.float64), ("alive", np.int64), ("rcv", np.int64),
                  ("sidx", np.int64), ("state", np.uint64)):
        setattr(paths, k, np.ascontiguousarray(getattr(paths, k), dt))
    return paths
