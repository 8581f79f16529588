"""Diffuse interreflection: the indirect illuminance [lx] at receivers from the set's surfaces.

Notes
-----
A Monte-Carlo gather (path tracing with next-event estimation). The indirect illuminance
at a receiver of normal n is E_ind = ∫ L(ω) cos θ dω over the hemisphere; the radiance of a
diffuse surface point x is L = ρ(x) E(x)/π, so with cosine-weighted directions
(pdf cos θ/π) each path estimates E_ind = Σ_j β_j ρ_j E_dir(x_j), where x_j is the j-th
surface the path meets, E_dir(x_j) its direct illuminance from the lamps (hard shadows,
gels included) on the side the path arrived from, and β_j the product of the reflectances
met before (β_1 = 1); T_j, the mean of the j-th terms over a receiver's paths, is the light
of its j-th bounce. A one-sided surface is black behind. A surface with transmittance k_t
lets the path through with probability P = k̄_t/(k̄_t + ρ̄) (weight k_t/P) or reflects it
(weight ρ/(1 − P)), so gels pass and tint indirect light without bias.

**The light not gathered, per RGB channel.** Every surface passes on at most
q_c = max_faces (ρ_c + k_t,c) of what it receives in channel c (capped at ``DECAY_CAP``),
and a surface point sees at most its whole hemisphere of other surfaces, so the transport
operator K of one bounce has ‖K‖_∞ ≤ q_c and the bounce terms decay at least as fast as
q_c^j once they have settled into the slowest mode: the remainder after k bounces is then
R_k,c ≤ T_k,c q_c/(1 − q_c) (``rgb_tail``; exact in the integrating sphere, where
T_j = E_d ρ^j, and an over-estimate where reflectances differ). It can be fooled only by
light that has not settled: a receiver that sees only unlit surfaces (under a table) has
T_1 = 0 and its light arrives from the second bounce on, so a bound after one bounce says
0. With ``lookahead`` the bound comes from one more bounce, traced but not gathered:
R_k,c ≤ T_k+1,c/(1 − q_c), which sees the table's second bounce (one bounce more of
cost). Each channel decays with its own q_c: a set of ρ = (0.9, 0.1, 0.1) keeps 0.9^k of
its red light after k bounces, however dark its luminance-weighted reflectance is.

**Bounces.** ``bounces=k`` follows exactly k bounces (``rgb`` is the k-bounce sum, biased
low by the remainder, which ``rgb_tail`` bounds). ``bounces=None`` is unbiased: every path
is followed for at least ``MIN_BOUNCES`` bounces and until its receiver's remainder bound is
below ``tolerance`` of the receiver's light (``direct`` plus what was gathered), then
Russian roulette ends it without bias: at each further surface the path survives with
probability p = min(1, max_c w_c) (w the surface's weight, ρ or k_t/P), and survivors carry
w/p, so E[estimate] is the whole series (Arvo and Kirk 1990; PBRT 4th ed. §13.2). Only a
path still alive after ``MAX_BOUNCES`` is cut, and ``rgb_tail`` bounds what it would have
brought. (A stop rule on the last bounce's share fails for receivers that only see dark
surfaces, whose light comes at the second bounce: measured in benchmarks/fidelity.py.)

The standard error per receiver is the sample standard deviation of the path estimates
over √S at its 95 % upper confidence bound (:func:`twin.sampling.se_upper_factor`: 1.08×
at 256 paths), so that 2 standard errors cover the exact value at least 95 % of the time
(tested for coverage on integrating spheres, grey and saturated, truncated or not).

Reference (tests): an integrating sphere of uniform reflectance ρ with any lamp inside has
E_ind = ρ E_d/(1 − ρ) on every inner point, E_d = Φ/(4πR²); after k bounces
E_d Σ_{j=1..k} ρ^j; per RGB channel with its own ρ_c.

References
----------
J. T. Kajiya, "The rendering equation", SIGGRAPH '86. J. Arvo, D. Kirk, "Particle
transport and image synthesis", SIGGRAPH '90 (Russian roulette). M. Pharr, W. Jakob,
G. Humphreys, "Physically Based Rendering", 4th ed., ch. 13 (path tracing, Russian
roulette).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.direct import LampPack, luminance, unit_contributions
from twin.geometry import Mesh
from twin.raycast import RayCaster
from twin.sampling import concentric_disc, se_upper_factor, unit_square
from twin.shadows import Occluders, pair_transmission
from twin.streams import POINT, point_hash, uniform_from
from twin.tolerances import PATH_CUTOFF

#: most bounces any path is followed
MAX_BOUNCES = 128
#: bounces every path is followed before Russian roulette may end it (``bounces=None``):
#: light under a table arrives at the second
MIN_BOUNCES = 2
#: ``bounces=None``: Russian roulette starts once a receiver's remainder bound is below this
#: share of its light (a smaller share: fewer random path ends, more bounces for every path)
ROULETTE_SHARE = 0.01
#: the largest per-bounce decay q_c used in the remainder bound (a lossless surface, ρ + k_t
#: = 1, gives no decay: the bound is then 1/(1 − DECAY_CAP) = 1000 times the last bounce)
DECAY_CAP = 1.0 - 1e-3


@dataclass(frozen=True)
class BounceResult:
    """Indirect illuminance at N receivers: ``rgb`` (N, 3) [lx] and its standard error
    ``rgb_err`` (N, 3) [lx]; ``lux``/``lux_err`` (N,) [lx]; ``bounces`` the most any path
    followed, ``samples`` paths per receiver; ``rgb_tail`` (N, 3) [lx] a bound on the light
    not gathered (0 where every path ended by itself or by Russian roulette);
    ``roulette`` whether Russian roulette ended paths (``bounces=None``); ``counts`` (N,)
    the paths of each receiver (None: ``samples`` each)."""

    rgb: np.ndarray
    rgb_err: np.ndarray
    lux: np.ndarray
    lux_err: np.ndarray
    bounces: int
    samples: int
    rgb_tail: np.ndarray
    roulette: bool = False
    counts: np.ndarray | None = None

    @property
    def paths(self) -> np.ndarray:
        """(N,) paths per receiver."""
        n = len(self.lux)
        return np.full(n, self.samples) if self.counts is None else np.asarray(self.counts)

    @property
    def lux_tail(self) -> np.ndarray:
        """(N,) bound on the illuminance not gathered [lx]."""
        return luminance(self.rgb_tail)


def direct_rgb(points: np.ndarray, normals: np.ndarray, pack: LampPack, occ: Occluders | None,
               eps: float) -> np.ndarray:
    """(N, 3) direct illuminance [lx] per RGB channel at ``points`` with hard shadows."""
    e = unit_contributions(points, normals, pack) * pack.output  # (N, L)
    if occ is not None and not occ.empty:
        ti, li = np.nonzero(e > 0)
        t = pair_transmission(occ, points[ti], normals[ti], pack.pos[li], eps)
        out = np.zeros((len(points), 3))
        np.add.at(out, ti, (e[ti, li])[:, None] * pack.rgb[li] * t)
        return out
    return np.einsum("nl,lc->nc", e, pack.rgb)  # no BLAS: the same bits in any batch


def decay_bound(mesh: Mesh) -> np.ndarray:
    """(3,) q_c [1]: the largest share of a channel's light any face of ``mesh`` passes on,
    max (ρ_c + k_t,c), capped at DECAY_CAP."""
    if mesh.n_faces == 0:
        return np.zeros(3)
    q = np.max(mesh.face_reflectance + mesh.face_transmittance, axis=0)
    return np.minimum(q, DECAY_CAP)


def tail_bound(last: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Bound [lx] on the light after a bounce whose own light is ``last`` (N, 3) [lx], for
    per-channel decays ``q`` (3,): T_k q/(1 − q) (see the module notes)."""
    return np.asarray(last, float) * (q / (1.0 - q))


def cosine_dirs(normals: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Cosine-weighted unit directions about ``normals`` (N, 3) from ``uv`` (N, 2) in [0, 1)²."""
    n = np.asarray(normals, float)
    xy = concentric_disc(uv)
    z = np.sqrt(np.clip(1.0 - np.einsum("ij,ij->i", xy, xy), 0.0, 1.0))
    a = np.where(np.abs(n[:, 0:1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(n, a)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    return xy[:, 0:1] * t + xy[:, 1:2] * b + z[:, None] * n


@dataclass
class _Paths:
    """The paths of the receivers: origins ``o``, directions ``d``, throughput ``beta`` and
    estimate ``acc`` (P, 3), the indices still ``alive``, each path's receiver ``rcv``, its
    sample index ``sidx`` among its receiver's and its receiver's random state ``state``
    (:func:`twin.streams.point_hash`); ``counts`` (n_r,) paths per receiver."""

    o: np.ndarray
    d: np.ndarray
    beta: np.ndarray
    acc: np.ndarray
    alive: np.ndarray
    rcv: np.ndarray
    sidx: np.ndarray
    state: np.ndarray
    counts: np.ndarray


@dataclass(frozen=True)
class _Vertex:
    """Where the alive paths ``idx`` meet a surface: point ``x``, incoming direction ``dd``,
    the normal ``ns`` of the side met, reflectance ``rho`` and transmittance ``kt`` (M, 3)."""

    idx: np.ndarray
    x: np.ndarray
    dd: np.ndarray
    ns: np.ndarray
    rho: np.ndarray
    kt: np.ndarray


#: random dimensions per bounce: through-or-reflect, roulette, the two of the new direction
DIMS_PER_BOUNCE = 4


def path_counts(samples, n_r: int) -> np.ndarray:
    """(n_r,) paths per receiver from ``samples`` (an int, or one count per receiver)."""
    s = np.asarray(samples, np.int64)
    return np.full(n_r, int(s)) if s.ndim == 0 else s.reshape(n_r).copy()


def first_uv(seed: int, state: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(P, 2) [0, 1)² of each receiver's first path directions: the first ``counts[i]``
    points of one scrambled Sobol sequence (of ``seed``), shifted per receiver by its own
    random vector modulo 1 (Cranley–Patterson rotation, from the receiver's stream), so each
    receiver's set is stratified, unbiased, and the same in any batch."""
    smax = int(counts.max(initial=0))
    sob = unit_square(smax, "sobol", np.random.default_rng(seed)) if smax else np.zeros((0, 2))
    shift = np.stack([uniform_from(state, POINT, 0), uniform_from(state, POINT, 1)], axis=1)
    rcv = np.repeat(np.arange(len(counts)), counts)
    sidx = _sample_index(counts)
    return (sob[sidx] + shift[rcv]) % 1.0


def _sample_index(counts: np.ndarray) -> np.ndarray:
    """(P,) each path's index among its receiver's paths (0 … counts[i] − 1)."""
    start = np.repeat(np.cumsum(counts) - counts, counts)
    return np.arange(int(counts.sum())) - start


def _start(p: np.ndarray, nr: np.ndarray, counts: np.ndarray, eps: float, seed: int,
           keys: np.ndarray) -> _Paths:
    """``counts[i]`` cosine-weighted paths from receiver i (:func:`first_uv`)."""
    state = point_hash(seed, keys)
    rcv = np.repeat(np.arange(len(p)), counts)
    n0 = nr[rcv]
    d = cosine_dirs(n0, first_uv(seed, state, counts))
    o = p[rcv] + eps * n0
    m = len(o)
    return _Paths(o, d, np.ones((m, 3)), np.zeros((m, 3)), np.arange(m), rcv,
                  _sample_index(counts), state[rcv], counts)


def _meet(paths: _Paths, mesh: Mesh, caster: RayCaster) -> _Vertex:
    """Cast the alive paths; keep those that meet a surface (the others leave the set)."""
    al = paths.alive
    h = caster.intersect(paths.o[al], paths.d[al])
    hit = h.hit
    idx, face, t = al[hit], h.face[hit], h.t[hit]
    dd = paths.d[idx]
    x = paths.o[idx] + t[:, None] * dd
    ng = mesh.face_normals[face]
    front = np.einsum("ij,ij->i", ng, dd) < 0
    ns = np.where(front[:, None], ng, -ng)  # the side the path came from
    seen = front | mesh.face_two_sided[face]
    rho = np.where(seen[:, None], mesh.face_reflectance[face], 0.0)
    return _Vertex(idx, x, dd, ns, rho, mesh.face_transmittance[face])


def _draw(paths: _Paths, idx: np.ndarray, j: int, k: int) -> np.ndarray:
    """The k-th uniform of bounce j of the paths ``idx`` (from each path's own stream)."""
    return uniform_from(paths.state[idx], paths.sidx[idx], DIMS_PER_BOUNCE * j + k)


def _onward(paths: _Paths, v: _Vertex, roulette: np.ndarray, eps: float, j: int) -> None:
    """Continue the paths at their j-th vertex ``v`` through a transmissive face or
    reflected; where ``roulette`` (per path of ``v``), Russian roulette on the surface's
    weight."""
    kbar, rbar = v.kt.mean(axis=1), v.rho.mean(axis=1)
    pt = np.where(kbar > 0, kbar / np.where(kbar + rbar > 0, kbar + rbar, 1.0), 0.0)
    through = _draw(paths, v.idx, j, 0) < pt
    w = np.where(through[:, None], v.kt / np.where(pt > 0, pt, 1.0)[:, None],
                 v.rho / np.where(pt < 1, 1.0 - pt, 1.0)[:, None])
    live = np.ones(len(v.idx), bool)
    if roulette.any():
        p = np.where(roulette, np.minimum(1.0, w.max(axis=1)), 1.0)
        live = _draw(paths, v.idx, j, 1) < p
        w = w / np.where(p > 0, p, 1.0)[:, None]
    uv = np.stack([_draw(paths, v.idx, j, 2), _draw(paths, v.idx, j, 3)], axis=1)
    nd = cosine_dirs(v.ns, uv)
    paths.beta[v.idx] *= w
    paths.d[v.idx] = np.where(through[:, None], v.dd, nd)
    paths.o[v.idx] = v.x + eps * np.where(through[:, None], v.dd, v.ns)
    keep = live & (np.max(paths.beta[v.idx], axis=1) > PATH_CUTOFF)
    paths.alive = v.idx[keep]


def _per_receiver(paths: _Paths, idx: np.ndarray, values: np.ndarray, n_r: int) -> np.ndarray:
    """(n_r, 3) mean over each receiver's paths of ``values`` (M, 3) of paths ``idx``."""
    r = paths.rcv[idx]
    return _sums(r, values, n_r) / np.maximum(paths.counts, 1)[:, None]


def _sums(r: np.ndarray, values: np.ndarray, n_r: int) -> np.ndarray:
    """(n_r, 3) sums of ``values`` (M, 3) by receiver ``r`` (in path order: the same sums
    whatever else the batch holds)."""
    return np.stack([np.bincount(r, values[:, c], minlength=n_r) for c in range(3)], axis=1)


def _result(paths: _Paths, n_r: int, bounces: int, tail: np.ndarray,
            roulette: bool) -> BounceResult:
    """Mean and standard error of the path estimates per receiver."""
    s = paths.counts
    rgb = _sums(paths.rcv, paths.acc, n_r) / np.maximum(s, 1)[:, None]
    dev = paths.acc - rgb[paths.rcv]
    ldev = luminance(dev)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = se_upper_factor(s) / np.sqrt(s * np.maximum(s - 1, 1))
    k = np.where(s > 1, k, np.inf)
    err = np.sqrt(_sums(paths.rcv, dev * dev, n_r)) * k[:, None]
    lux_err = np.sqrt(np.bincount(paths.rcv, ldev * ldev, minlength=n_r)) * k
    return BounceResult(rgb, err, luminance(rgb), lux_err, bounces, int(s.max(initial=0)),
                        tail, roulette, s)


def indirect(points: np.ndarray, normals: np.ndarray, pack: LampPack, mesh: Mesh,
             caster: RayCaster, occ: Occluders, eps: float, samples=256,
             bounces: int | None = None, tolerance: float = ROULETTE_SHARE, seed: int = 0,
             direct: np.ndarray | None = None, lookahead: bool = False,
             keys: np.ndarray | None = None) -> BounceResult:
    """Indirect illuminance [lx] at receivers ``points`` (N, 3) [m] of unit ``normals``.

    ``caster`` casts against all of ``mesh``; ``occ`` answers shadow rays; ``eps`` [m] the
    ray offset; ``samples`` paths per receiver (an int, or (N,) counts); ``bounces`` k, or
    None: unbiased, Russian roulette once a receiver's remainder bound is below
    ``tolerance`` [1] of its light, ``direct`` (N,) [lx] plus what was gathered (see the
    module notes); ``lookahead``: with ``bounces`` k, bound the rest from one more bounce,
    traced but not gathered. ``keys`` (N,) integers: each receiver's random stream (default
    0 … N − 1; :mod:`twin.streams`): a receiver's numbers depend only on ``seed``, its key
    and its own paths, never on the other receivers of the call.
    """
    p = np.asarray(points, float)
    nr = np.asarray(normals, float)
    n_r = len(p)
    counts = path_counts(samples, n_r)
    zero = np.zeros((n_r, 3))
    if n_r == 0 or mesh.n_faces == 0 or counts.max(initial=0) <= 0:
        return BounceResult(zero, zero, np.zeros(n_r), np.zeros(n_r), 0,
                            int(counts.max(initial=0)), zero, False, counts)
    keys = np.arange(n_r) if keys is None else np.asarray(keys)
    return _gather(p, nr, pack, mesh, caster, occ, eps, counts, bounces, tolerance, seed,
                   direct, lookahead, keys)


def _gather(p, nr, pack, mesh, caster, occ, eps, counts, bounces, tolerance, seed, direct,
            lookahead, keys) -> BounceResult:
    """The numpy reference gather (see :func:`indirect`)."""
    n_r = len(p)
    zero = np.zeros((n_r, 3))
    q = decay_bound(mesh)
    auto = bounces is None
    kmax = MAX_BOUNCES if auto else int(bounces)
    light0 = np.zeros(n_r) if direct is None else np.asarray(direct, float)
    paths = _start(p, nr, counts, eps, seed, keys)
    switched = np.zeros(n_r, bool)
    tail, done = zero, 0
    for j in range(1, kmax + 1):
        v = _meet(paths, mesh, caster)
        if len(v.idx) == 0:
            tail = zero
            break
        add = paths.beta[v.idx] * v.rho * direct_rgb(v.x, v.ns, pack, occ, eps)
        paths.acc[v.idx] += add
        done = j
        tail = tail_bound(_per_receiver(paths, v.idx, add, n_r), q)
        if j == kmax:
            break
        if auto and j >= MIN_BOUNCES:
            light = light0 + luminance(_sums(paths.rcv, paths.acc, n_r)
                                       / np.maximum(counts, 1)[:, None])
            switched |= luminance(tail) <= tolerance * light
        _onward(paths, v, switched[paths.rcv[v.idx]], eps, j)
        if len(paths.alive) == 0:
            tail = zero
            break
    if lookahead and not auto and done == kmax > 0:
        tail = _lookahead_tail(paths, v, mesh, caster, pack, occ, eps, kmax, q)
    return _result(paths, n_r, done, tail, bool(switched.any()))


def _lookahead_tail(paths: _Paths, v: _Vertex, mesh: Mesh, caster: RayCaster, pack: LampPack,
                    occ: Occluders, eps: float, k: int, q: np.ndarray) -> np.ndarray:
    """(n_r, 3) bound [lx] on the light after the last bounce k, from the next one's light
    T_{k+1} (traced, not gathered): T_{k+1}/(1 − q)."""
    n_r = len(paths.counts)
    _onward(paths, v, np.zeros(len(v.idx), bool), eps, k)
    if len(paths.alive) == 0:
        return np.zeros((n_r, 3))
    w = _meet(paths, mesh, caster)
    nxt = paths.beta[w.idx] * w.rho * direct_rgb(w.x, w.ns, pack, occ, eps)
    t = _per_receiver(paths, w.idx, nxt, n_r)
    return t + tail_bound(t, q)
