"""The state of the bounce gather's paths, shared by its numpy reference (:mod:`twin.bounce`)
and its compiled path (:mod:`twin.bounce_native`): constants, the result, the direct light at
path vertices, the decay bound, the paths' start and the per-receiver statistics.

Notes
-----
See :mod:`twin.bounce` for the estimator. Every number a path draws comes from its
receiver's stream (:mod:`twin.streams`: the global seed, the receiver's key, the path's index
among its receiver's and the decision), and every per-receiver sum runs over that receiver's
paths in their order (``np.bincount``), so a receiver's result is the same bits in any batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.direct import LampPack, luminance, unit_contributions
from twin.geometry import Mesh
from twin.sampling import concentric_disc, se_upper_factor, unit_square
from twin.shadows import Occluders, pair_transmission
from twin.streams import POINT, point_hash, uniform_from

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
class Paths:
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
    sob, shift = first_points(seed, state, counts)
    rcv = np.repeat(np.arange(len(counts)), counts)
    return (sob[sample_index(counts)] + shift[rcv]) % 1.0


def first_points(seed: int, state: np.ndarray, counts: np.ndarray,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The parts of :func:`first_uv`: the Sobol points (max counts, 2) and each receiver's
    shift (N, 2)."""
    smax = int(counts.max(initial=0))
    sob = unit_square(smax, "sobol", np.random.default_rng(seed)) if smax else np.zeros((0, 2))
    shift = np.stack([uniform_from(state, POINT, 0), uniform_from(state, POINT, 1)], axis=1)
    return sob, shift


def sample_index(counts: np.ndarray) -> np.ndarray:
    """(P,) each path's index among its receiver's paths (0 … counts[i] − 1)."""
    start = np.repeat(np.cumsum(counts) - counts, counts)
    return np.arange(int(counts.sum())) - start


def start_paths(p: np.ndarray, nr: np.ndarray, counts: np.ndarray, eps: float, seed: int,
                keys: np.ndarray, rays=None) -> Paths:
    """``counts[i]`` cosine-weighted paths from receiver i (:func:`first_uv`). ``rays``:
    a compiled stand-in for the first segments, ``rays(p, nr, rcv, sidx, sob, shift, eps)
    -> (o, d)`` with the numbers of the numpy code here (twin/bounce_native.py)."""
    state = point_hash(seed, keys)
    rcv = np.repeat(np.arange(len(p)), counts)
    sidx = sample_index(counts)
    if rays is not None:
        o, d = rays(p, nr, rcv, sidx, *first_points(seed, state, counts), eps)
    else:
        n0 = nr[rcv]
        d = cosine_dirs(n0, first_uv(seed, state, counts))
        o = p[rcv] + eps * n0
    m = len(o)
    return Paths(o, d, np.ones((m, 3)), np.zeros((m, 3)), np.arange(m), rcv, sidx,
                 state[rcv], counts)


def receiver_means(paths: Paths, idx: np.ndarray, values: np.ndarray, n_r: int) -> np.ndarray:
    """(n_r, 3) mean over each receiver's paths of ``values`` (M, 3) of paths ``idx``."""
    r = paths.rcv[idx]
    return receiver_sums(r, values, n_r) / np.maximum(paths.counts, 1)[:, None]


def receiver_sums(r: np.ndarray, values: np.ndarray, n_r: int) -> np.ndarray:
    """(n_r, 3) sums of ``values`` (M, 3) by receiver ``r`` (in path order: the same sums
    whatever else the batch holds)."""
    return np.stack([np.bincount(r, values[:, c], minlength=n_r) for c in range(3)], axis=1)


def result_of(paths: Paths, n_r: int, bounces: int, tail: np.ndarray,
            roulette: bool) -> BounceResult:
    """Mean and standard error of the path estimates per receiver."""
    s = paths.counts
    rgb = receiver_sums(paths.rcv, paths.acc, n_r) / np.maximum(s, 1)[:, None]
    dev = paths.acc - rgb[paths.rcv]
    ldev = luminance(dev)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = se_upper_factor(s) / np.sqrt(s * np.maximum(s - 1, 1))
    k = np.where(s > 1, k, 0.0)  # no paths: no estimate and no error (pooled with weight 0)
    err = np.sqrt(receiver_sums(paths.rcv, dev * dev, n_r)) * k[:, None]
    lux_err = np.sqrt(np.bincount(paths.rcv, ldev * ldev, minlength=n_r)) * k
    err[s == 1], lux_err[s == 1] = np.inf, np.inf  # one path: its error is unknown
    return BounceResult(rgb, err, luminance(rgb), lux_err, bounces, int(s.max(initial=0)),
                        tail, roulette, s)
