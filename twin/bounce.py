"""Diffuse interreflection: the indirect illuminance [lx] at receivers from the set's surfaces.

Notes
-----
A Monte-Carlo gather (path tracing with next-event estimation). The indirect illuminance
at a receiver of normal n is E_ind = ∫ L(ω) cos θ dω over the hemisphere; the radiance of a
diffuse surface point x is L = ρ(x) E(x)/π, so with cosine-weighted directions
(pdf cos θ/π) each path estimates E_ind = Σ_j β_j ρ_j E_dir(x_j), where x_j is the j-th
surface the path meets, E_dir(x_j) its direct illuminance from the lamps (hard shadows,
gels included) on the side the path arrived from, and β_j the product of the reflectances
met before (β_1 = 1). k bounces keep j ≤ k. A one-sided surface is black behind.
A surface with transmittance k_t lets the path through with probability
P = k̄_t/(k̄_t + ρ̄) (weight k_t/P) or reflects it (weight ρ/(1 − P)), so gels pass and tint
indirect light without bias.

Reference (tests): an integrating sphere of uniform reflectance ρ with any lamp inside has
E_ind = ρ E_d/(1 − ρ) on every inner point, E_d = Φ/(4πR²); after k bounces
E_d Σ_{j=1..k} ρ^j. With ``bounces=None`` the gather follows k bounces with
ρ_max^(k+1) ≤ ε (1 − ρ_max) (:func:`bounces_for`): the remainder is then below ε of the total
in the sphere, and no more than that anywhere the reflectances are ≤ ρ_max. (A stop rule on
the last bounce's share fails for receivers that only see dark surfaces, whose light comes
at the second bounce: measured in benchmarks/fidelity.py.)

The standard error per receiver is the sample standard deviation of the path estimates
over √S (the first direction is scrambled Sobol, so it is a conservative estimate).

References
----------
J. T. Kajiya, "The rendering equation", SIGGRAPH '86. M. Pharr, W. Jakob, G. Humphreys,
"Physically Based Rendering", 4th ed., ch. 13 (path tracing, Russian roulette).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.direct import LUMA, LampPack, unit_contributions
from twin.geometry import Mesh
from twin.raycast import RayCaster
from twin.sampling import concentric_disc, unit_square
from twin.shadows import Occluders, pair_transmission
from twin.tolerances import PATH_CUTOFF

#: most bounces followed when the count is left to the tolerance
MAX_BOUNCES = 64


@dataclass(frozen=True)
class BounceResult:
    """Indirect illuminance at N receivers: ``rgb`` (N, 3) [lx] and its standard error
    ``rgb_err`` (N, 3) [lx]; ``lux``/``lux_err`` (N,) [lx]; ``bounces`` followed, ``samples``
    per receiver, and ``last_share`` the last bounce's share of the total light [1]."""

    rgb: np.ndarray
    rgb_err: np.ndarray
    lux: np.ndarray
    lux_err: np.ndarray
    bounces: int
    samples: int
    last_share: float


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
    return e @ pack.rgb


def bounces_for(rho_max: float, tolerance: float) -> int:
    """Bounces k after which the light not yet gathered is below ``tolerance`` [1] of the
    total: ρ_max^(k+1) ≤ ε (1 − ρ_max) — exact for the integrating sphere, where the
    remainder after k bounces is ρ^(k+1) of the total, and an upper bound for any set whose
    reflectances are ≤ ρ_max [1]."""
    if rho_max <= 0.0:
        return 1
    if rho_max >= 1.0 or tolerance <= 0.0:
        return MAX_BOUNCES
    k = math.ceil(math.log(tolerance * (1.0 - rho_max)) / math.log(rho_max)) - 1
    return int(min(MAX_BOUNCES, max(1, k)))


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


def indirect(points: np.ndarray, normals: np.ndarray, pack: LampPack, mesh: Mesh,
             caster: RayCaster, occ: Occluders, eps: float, samples: int = 256,
             bounces: int | None = 3, tolerance: float = 0.01, seed: int = 0,
             ) -> BounceResult:
    """Indirect illuminance [lx] at receivers ``points`` (N, 3) [m] of unit ``normals``.

    ``caster`` casts against all of ``mesh``; ``occ`` answers shadow rays; ``eps`` [m] the
    ray offset; ``samples`` paths per receiver; ``bounces`` k (None: until the tail is below
    ``tolerance`` [1]).
    """
    p = np.asarray(points, float)
    nr = np.asarray(normals, float)
    n_r, s = len(p), int(samples)
    zero = np.zeros((n_r, 3))
    if n_r == 0 or mesh.n_faces == 0 or s <= 0:
        return BounceResult(zero, zero, np.zeros(n_r), np.zeros(n_r), 0, s, 0.0)
    rng = np.random.default_rng(seed)
    rho_f = mesh.face_reflectance
    kt_f = mesh.face_transmittance
    two = mesh.face_two_sided
    rho_max = float(np.max(rho_f @ LUMA)) if len(rho_f) else 0.0
    kmax = int(bounces) if bounces is not None else bounces_for(rho_max, tolerance)

    o = np.repeat(p, s, axis=0)
    n0 = np.repeat(nr, s, axis=0)
    # one scrambled Sobol set, shifted per receiver by a random vector modulo 1
    # (Cranley–Patterson rotation): each receiver's set stays stratified and unbiased
    uv = (unit_square(s, "sobol", rng)[None] + rng.random((n_r, 1, 2))) % 1.0
    uv = uv.reshape(-1, 2)
    d = cosine_dirs(n0, uv)
    o = o + eps * n0
    beta = np.ones((len(o), 3))
    acc = np.zeros((len(o), 3))  # per-path estimate
    alive = np.arange(len(o))
    done = 0
    last_share = 0.0
    for j in range(1, kmax + 1):
        if len(alive) == 0:
            break
        h = caster.intersect(o[alive], d[alive])
        hit = h.hit
        alive, face, t = alive[hit], h.face[hit], h.t[hit]
        if len(alive) == 0:
            done = j
            break
        dd = d[alive]
        x = o[alive] + t[:, None] * dd
        ng = mesh.face_normals[face]
        front = np.einsum("ij,ij->i", ng, dd) < 0
        ns = np.where(front[:, None], ng, -ng)  # the side the path came from
        rho = np.where((front | two[face])[:, None], rho_f[face], 0.0)
        e_dir = direct_rgb(x, ns, pack, occ, eps)
        add = beta[alive] * rho * e_dir
        acc[alive] += add
        done = j
        total = float(np.mean(acc @ LUMA))
        last_share = float(np.sum(add @ LUMA)) / len(o) / total if total > 0 else 0.0
        if j == kmax:
            break
        # continue the paths: through a transmissive face or reflected
        kt = kt_f[face]
        kbar, rbar = kt.mean(axis=1), rho.mean(axis=1)
        pt = np.where(kbar > 0, kbar / np.where(kbar + rbar > 0, kbar + rbar, 1.0), 0.0)
        through = rng.random(len(alive)) < pt
        w = np.where(through[:, None], kt / np.where(pt > 0, pt, 1.0)[:, None],
                     rho / np.where(pt < 1, 1.0 - pt, 1.0)[:, None])
        beta[alive] *= w
        nd = cosine_dirs(ns, rng.random((len(alive), 2)))
        d[alive] = np.where(through[:, None], dd, nd)
        o[alive] = x + eps * np.where(through[:, None], dd, ns)
        alive = alive[np.max(beta[alive], axis=1) > PATH_CUTOFF]
    est = acc.reshape(n_r, s, 3)
    rgb = est.mean(axis=1)
    err = est.std(axis=1, ddof=1) / np.sqrt(s) if s > 1 else np.full((n_r, 3), np.inf)
    lum = est @ LUMA
    lux_err = lum.std(axis=1, ddof=1) / np.sqrt(s) if s > 1 else np.full(n_r, np.inf)
    return BounceResult(rgb, err, rgb @ LUMA, lux_err, done, s, last_share)
