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

from twin import bounce_native
from twin.direct import LampPack, luminance
from twin.geometry import Mesh
from twin.paths import (
    DECAY_CAP,
    DIMS_PER_BOUNCE,
    MAX_BOUNCES,
    MIN_BOUNCES,
    ROULETTE_SHARE,
    BounceResult,
    Paths,
    cosine_dirs,
    decay_bound,
    direct_rgb,
    path_counts,
    receiver_means,
    receiver_sums,
    result_of,
    start_paths,
    tail_bound,
)
from twin.raycast import RayCaster
from twin.shadows import Occluders
from twin.streams import uniform_from
from twin.tolerances import PATH_CUTOFF

__all__ = ["DECAY_CAP", "MAX_BOUNCES", "MIN_BOUNCES", "ROULETTE_SHARE", "BounceResult",
           "cosine_dirs", "decay_bound", "direct_rgb", "indirect", "tail_bound"]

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


def _meet(paths: Paths, mesh: Mesh, caster: RayCaster) -> _Vertex:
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


def _draw(paths: Paths, idx: np.ndarray, j: int, k: int) -> np.ndarray:
    """The k-th uniform of bounce j of the paths ``idx`` (from each path's own stream)."""
    return uniform_from(paths.state[idx], paths.sidx[idx], DIMS_PER_BOUNCE * j + k)


def _onward(paths: Paths, v: _Vertex, roulette: np.ndarray, eps: float, j: int) -> None:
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
    if bounce_native.usable(caster):
        return bounce_native.gather(p, nr, pack, mesh, caster, occ, eps, counts, bounces,
                                    tolerance, seed, direct, lookahead, keys)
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
    paths = start_paths(p, nr, counts, eps, seed, keys)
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
        tail = tail_bound(receiver_means(paths, v.idx, add, n_r), q)
        if j == kmax:
            break
        if auto and j >= MIN_BOUNCES:
            light = light0 + luminance(receiver_sums(paths.rcv, paths.acc, n_r)
                                       / np.maximum(counts, 1)[:, None])
            switched |= luminance(tail) <= tolerance * light
        _onward(paths, v, switched[paths.rcv[v.idx]], eps, j)
        if len(paths.alive) == 0:
            tail = zero
            break
    if lookahead and not auto and done == kmax > 0:
        tail = _lookahead_tail(paths, v, mesh, caster, pack, occ, eps, kmax, q)
    return result_of(paths, n_r, done, tail, bool(switched.any()))


def _lookahead_tail(paths: Paths, v: _Vertex, mesh: Mesh, caster: RayCaster, pack: LampPack,
                    occ: Occluders, eps: float, k: int, q: np.ndarray) -> np.ndarray:
    """(n_r, 3) bound [lx] on the light after the last bounce k, from the next one's light
    T_{k+1} (traced, not gathered): T_{k+1}/(1 − q)."""
    n_r = len(paths.counts)
    _onward(paths, v, np.zeros(len(v.idx), bool), eps, k)
    if len(paths.alive) == 0:
        return np.zeros((n_r, 3))
    w = _meet(paths, mesh, caster)
    nxt = paths.beta[w.idx] * w.rho * direct_rgb(w.x, w.ns, pack, occ, eps)
    t = receiver_means(paths, w.idx, nxt, n_r)
    return t + tail_bound(t, q)
