"""Disc samples for lamps of radius r > 0, and soft shadows with their errors.

Notes
-----
A lamp of radius r is an emitting disc centred on its position, facing its aim. The soft
visibility of the disc from a receiver p is the weighted fraction of the disc that p sees,

    V = Σ_i w_i T_i / Σ_i w_i,   w_i = max(cos θ_e,i, 0) · max(cos θ_r,i, 0) / d_i²

with T_i the RGB transmission of the segment to disc point q_i (:mod:`twin.shadows`),
θ_e the emission angle at q_i (to the aim), θ_r the incidence angle at p and d_i = |q_i − p|:
the Lambertian disc's kernel, so V = 1 when nothing is in the way and the direct model's
value is kept exactly; the soft level multiplies the direct illuminance by V.

Samples: [0, 1)² points (scrambled Sobol via scipy.stats.qmc, jittered strata, or plain
random) mapped to the unit disc by Shirley and Chiu's concentric map, which keeps
stratification; each (receiver, lamp) pair gets the pattern rotated by its own random
angle, so an occluder edge never lines up with the sampling grid. The error comes from R
independent randomisations (randomised QMC): the n samples are split into R groups of n/R,
each group estimates V, SE = std(V_k)/√R, taken at its 95 % upper confidence bound; where
the groups cannot show the spread (every sample agreed, or every group lit as many of its
samples) a rule-of-three bound on the part of the disc no sample saw is added
(:func:`soft_error`; coverage against exact penumbrae in benchmarks/softcov.py). Plain
Monte Carlo error falls as n^-1/2; scrambled Sobol and jittered strata fall near n^-3/4 on
penumbrae.

References
----------
P. Shirley, K. Chiu, "A low distortion map between disk and square", J. Graphics Tools
2(3), 1997. A. B. Owen, "Scrambling Sobol' and Niederreiter–Xing points", J. Complexity 14,
1998. P. L'Ecuyer, C. Lemieux, "Variance reduction via lattice rules", Management Sci. 2000
(randomised QMC error estimates). B. D. Jovanovic, P. S. Levy, "A look at the rule of
three", The American Statistician 51(2), 1997.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from twin.shadows import Occluders, cone_may_block, pair_transmission
from twin.streams import POINT, uniform

METHODS = ("sobol", "stratified", "random")
#: randomisations used for the standard error
REPLICATES = 8
#: confidence of :func:`se_upper_factor`'s bound on a standard error (and of
#: :func:`soft_error`'s bound on the part of a disc no sample saw)
SE_CONFIDENCE = 0.95
#: samples whose transmissions differ by at most this agree [1]
UNANIMOUS = 1e-12


def unit_square(n: int, method: str = "sobol", rng: np.random.Generator | None = None,
                ) -> np.ndarray:
    """(n, 2) points in [0, 1)²: scrambled Sobol, jittered strata (n rounded to a square
    grid, the rest random) or random."""
    rng = rng or np.random.default_rng()
    if method == "sobol":
        from scipy.stats import qmc  # here, not at import: scipy.stats costs ~0.3 s

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # n not a power of 2: still fine
            return qmc.Sobol(d=2, scramble=True, seed=rng).random(n)
    if method == "stratified":
        k = int(np.floor(np.sqrt(n)))
        i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
        grid = (np.column_stack([i.ravel(), j.ravel()]) + rng.random((k * k, 2))) / k
        return np.vstack([grid, rng.random((n - k * k, 2))])
    if method == "random":
        return rng.random((n, 2))
    raise ValueError(f"unknown sampling method '{method}' ({', '.join(METHODS)})")


def se_upper_factor(n: int | np.ndarray, confidence: float = SE_CONFIDENCE) -> np.ndarray:
    """Factor [1] that turns a standard error estimated from ``n`` samples into its upper
    confidence bound at ``confidence``: √((n − 1)/χ²_{1−confidence, n−1}) (1.08 at n = 256,
    1.44 at n = 16; inf for n < 2).

    Notes
    -----
    A sample standard deviation s from n values has (n − 1)s²/σ² ~ χ²_{n−1} for normal
    values, so σ ≤ s √((n − 1)/χ²_{α, n−1}) with probability 1 − α. With s itself, an error
    bar shrinks by chance as often as it grows, and "within 2 standard errors" covers the
    truth less than 95 % of the time (measured on the integrating spheres of
    tests/geometry/test_bounce_exact.py: 90–94 % with 16–256 paths); with the bound it
    covers it at least 95 % of the time.
    """
    dof = np.asarray(n, float) - 1.0
    from scipy.stats import chi2

    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.sqrt(dof / chi2.ppf(1.0 - confidence, np.maximum(dof, 1.0)))
    return np.where(dof >= 1.0, out, np.inf)


def concentric_disc(uv: np.ndarray) -> np.ndarray:
    """Shirley–Chiu map of (n, 2) points in [0, 1)² to the unit disc (n, 2)."""
    a = 2.0 * np.asarray(uv, float) - 1.0
    x, y = a[:, 0], a[:, 1]
    big_x = np.abs(x) > np.abs(y)
    r = np.where(big_x, x, y)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(big_x, 0.25 * np.pi * y / np.where(x == 0, 1, x),
                       0.5 * np.pi - 0.25 * np.pi * x / np.where(y == 0, 1, y))
    phi = np.where((x == 0) & (y == 0), 0.0, phi)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def disc_samples(n: int, method: str = "sobol", rng: np.random.Generator | None = None,
                 ) -> np.ndarray:
    """(n, 2) sample points on the unit disc."""
    return concentric_disc(unit_square(n, method, rng))


def soft_transmission(occ: Occluders, points: np.ndarray, normals: np.ndarray | None,
                      lamp_pos: np.ndarray, lamp_frame: np.ndarray, radius: np.ndarray,
                      n: int, eps: float, method: str = "sobol", seed: int = 0,
                      replicates: int = REPLICATES, keys: np.ndarray | None = None,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Soft RGB visibility [1] of disc lamps from receivers, per pair, and its error.

    ``points``, ``normals`` (P, 3) receivers [m]; ``lamp_pos`` (P, 3) [m], ``lamp_frame``
    (P, 3, 3) rows x, y, aim, ``radius`` (P,) [m] of each pair's lamp; ``n`` samples per
    pair (split into ``replicates`` independent randomisations). Returns mean (P, 3) and
    error (P, 3): the replicates' standard error at its upper confidence bound, or where
    every sample agreed, the bound on the part of the disc no sample saw
    (:func:`soft_error`).
    ``keys`` (P,) integers: each pair's random stream for its rotation (:mod:`twin.streams`),
    so a pair's result does not depend on the other pairs of the call (None: one stream for
    the call, from ``seed``).
    """
    p = np.asarray(points, float)
    npair = len(p)
    if npair == 0:
        return np.ones((0, 3)), np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    reps = max(2, min(replicates, n))
    per = max(1, n // reps)
    nrm = None if normals is None else np.asarray(normals, float)
    est = np.empty((reps, npair, 3))
    t_sum = np.empty((reps, npair, 3))
    t_lo, t_hi, w_all = np.full((npair, 3), np.inf), np.full((npair, 3), -np.inf), 0.0
    if keys is None:
        ang = rng.uniform(0.0, 2 * np.pi, npair)  # per-pair rotation of the pattern
    else:
        ang = 2 * np.pi * uniform(seed, keys, POINT, 0)
    ca, sa = np.cos(ang), np.sin(ang)
    for k in range(reps):
        uv = disc_samples(per, method, rng)  # (per, 2)
        u = ca[:, None] * uv[None, :, 0] - sa[:, None] * uv[None, :, 1]  # (P, per)
        v = sa[:, None] * uv[None, :, 0] + ca[:, None] * uv[None, :, 1]
        r = radius[:, None]
        q = (lamp_pos[:, None, :] + (r * u)[..., None] * lamp_frame[:, None, 0, :]
             + (r * v)[..., None] * lamp_frame[:, None, 1, :])  # (P, per, 3)
        pp = np.broadcast_to(p[:, None, :], q.shape).reshape(-1, 3)
        nn = None if nrm is None else np.broadcast_to(nrm[:, None, :], q.shape).reshape(-1, 3)
        t = pair_transmission(occ, pp, nn, q.reshape(-1, 3), eps).reshape(npair, per, 3)
        w = _disc_weights(p, nrm, q, lamp_frame[:, 2, :])
        wsum = w.sum(axis=1)
        safe = np.where(wsum > 0, wsum, 1.0)
        est[k] = np.where((wsum > 0)[:, None],
                          np.einsum("ps,psc->pc", w, t) / safe[:, None],
                          t.mean(axis=1))
        t_sum[k] = t.sum(axis=1)
        t_lo, t_hi = np.minimum(t_lo, t.min(axis=1)), np.maximum(t_hi, t.max(axis=1))
        w_all = w_all + wsum
    seen = SoftSamples(est, np.ptp(t_sum, axis=0) <= UNANIMOUS * per, t_lo, t_hi,
                       w_all / (reps * per), reps * per)
    err = soft_error(seen, occ, p, nrm, lamp_pos, lamp_frame, radius, eps)
    return est.mean(axis=0), err


@dataclass(frozen=True)
class SoftSamples:
    """What :func:`soft_transmission` saw of each pair's disc: the replicates' estimates
    ``est`` (R, P, 3) [1]; ``tied`` (P, 3) where every replicate's samples summed to the
    same transmission (the same number of samples lit); the lowest and highest
    transmission of any sample ``t_lo``, ``t_hi`` (P, 3) [1]; the mean disc kernel
    ``w_mean`` (P,) [1/m²] over the ``m`` samples."""

    est: np.ndarray
    tied: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray
    w_mean: np.ndarray
    m: int


def soft_error(seen: SoftSamples, occ: Occluders, p: np.ndarray, nrm: np.ndarray | None,
               lamp_pos: np.ndarray, lamp_frame: np.ndarray, radius: np.ndarray, eps: float,
               confidence: float = SE_CONFIDENCE) -> np.ndarray:
    """(P, 3) error [1] of soft visibilities, per pair and RGB channel (see Notes).

    Notes
    -----
    Where the samples differ: the standard error of the R replicates' mean, std(V_k)/√R,
    at its upper confidence bound (:func:`se_upper_factor`: 1.80× at R = 8, with R − 1 = 7
    degrees of freedom; the plain standard error covered a half-plane penumbra within 2 of
    it only 76–91 % of the time at 16–256 samples, benchmarks/softcov.py), and at most half
    the range the visibility can still be in, max(V, 1 − V)/2 (with few replicates the
    bound is wide: 16× at R = 2).

    Where every one of the m samples saw the same transmission T (a disc seen whole, none of
    it, or all through one gel) the replicates agree and their spread says nothing: a part
    of the disc no sample hit may still differ. With m samples, each uniform on the disc
    (stratified samples miss a region no more often than independent ones), a region of
    area fraction f is missed by all of them with probability ≤ (1 − f)^m ≤ e^(−fm), so at
    ``confidence`` 1 − α the unseen fraction is f < −ln α / m (the rule of three: 3.0/m at
    95 %). Its weight in V is at most f·ŵ/w̄, ŵ a bound on the disc kernel over the disc
    (:func:`kernel_peak`) and w̄ its sampled mean, and its transmission differs from T by at
    most max(T, 1 − T). The error is half that bound, so that 2 errors are the bound, and
    at most half the range. It is 0 for a disc seen whole where the cone from the receiver
    to the disc meets no occluder's box (:func:`twin.shadows.cone_may_block`): nothing can
    be in the way there.

    Where the samples differ but every replicate lit as many of its samples (``tied``:
    the replicates then differ only by the kernel's weights, common with 2 samples per
    replicate and an edge through the disc's middle), the spread misses the chance of a
    replicate lighting one sample more or fewer, < −ln α/R per replicate at 1 − α: the
    same bound with the range t_max − t_min of the samples' transmissions is combined with
    the standard error (without it: 94–96 % coverage of a half-plane at 16 samples).
    """
    est, reps = seen.est, len(seen.est)
    err = est.std(axis=0, ddof=1) / np.sqrt(reps) * float(se_upper_factor(reps, confidence))
    v = np.clip(est.mean(axis=0), 0.0, 1.0)
    most = 0.5 * np.maximum(v, 1.0 - v)  # 2 errors: the whole range V can still be in
    same = seen.t_hi - seen.t_lo <= UNANIMOUS
    tied = seen.tied | same
    if not tied.any():
        return np.minimum(err, most)
    idx = np.flatnonzero(tied.any(axis=1))
    peak = kernel_peak(p[idx], None if nrm is None else nrm[idx], lamp_pos[idx],
                       lamp_frame[idx, 2, :], radius[idx])
    wm = seen.w_mean[idx]
    ratio = np.where(wm > 0, peak / np.where(wm > 0, wm, 1.0), 1.0)
    share = np.minimum(-np.log(1.0 - confidence) * ratio / (2.0 * seen.m), 0.5)
    t = np.clip(seen.t_lo[idx], 0.0, 1.0)
    span = np.where(same[idx], np.maximum(t, 1.0 - t), seen.t_hi[idx] - seen.t_lo[idx])
    floor = share[:, None] * span
    lit = np.all(same[idx], axis=1) & np.all(t >= 1.0 - UNANIMOUS, axis=1)
    if lit.any():
        j = idx[lit]
        clear = ~cone_may_block(p[j], None if nrm is None else nrm[j], lamp_pos[j],
                                radius[j], eps, occ.part_bounds)
        floor[np.flatnonzero(lit)[clear]] = 0.0
    # samples that all agree: the replicates differ only by rounding
    err[idx] = np.where(same[idx], floor, np.where(tied[idx], np.hypot(err[idx], floor),
                                                   err[idx]))
    return np.minimum(err, most)


def kernel_peak(p: np.ndarray, nrm: np.ndarray | None, centre: np.ndarray, aim: np.ndarray,
                radius: np.ndarray) -> np.ndarray:
    """(P,) upper bound [1/m²] of the disc kernel cos θ_e cos θ_r / d² over discs (centre,
    unit aim, radius) [m] seen from receivers ``p`` [m] of unit normals ``nrm`` (None: cos θ_r
    taken as 1).

    Notes
    -----
    With h = aim·(p − c) the receiver's height over the disc's plane, cos θ_e = h/d, and
    d ≥ d_min, d_min² = h² + max(ρ − r, 0)², ρ the receiver's distance from the axis. For a
    disc point q, n·(q − p) ≤ n·(c − p) + r|n_⊥| = U (n_⊥ the part of n in the disc's
    plane), so cos θ_r = n·(q − p)/d ≤ min(1, U/d_min) and the kernel is at most
    h/d_min³ · min(1, U/d_min); 0 where h ≤ 0 (the receiver is behind the disc).
    """
    v = np.asarray(p, float) - centre
    h = np.einsum("ij,ij->i", v, aim)
    rho = np.linalg.norm(v - h[:, None] * aim, axis=1)
    d2 = np.maximum(h * h + np.maximum(rho - radius, 0.0) ** 2, np.finfo(float).tiny)
    d = np.sqrt(d2)
    cos_r = 1.0
    if nrm is not None:
        n_along = np.einsum("ij,ij->i", nrm, aim)
        n_perp = np.sqrt(np.maximum(np.einsum("ij,ij->i", nrm, nrm) - n_along ** 2, 0.0))
        cos_r = np.clip((-np.einsum("ij,ij->i", nrm, v) + radius * n_perp) / d, 0.0, 1.0)
    return np.where(h > 0, np.maximum(h, 0.0) * cos_r / (d2 * d), 0.0)


def _disc_weights(p: np.ndarray, nrm: np.ndarray | None, q: np.ndarray, aim: np.ndarray,
                  ) -> np.ndarray:
    """(P, S) Lambertian disc kernel cos θ_e cos θ_r / d² for receivers p and disc points q."""
    v = p[:, None, :] - q  # lamp → receiver
    d2 = np.einsum("psk,psk->ps", v, v)
    d2 = np.maximum(d2, np.finfo(float).tiny)
    inv = 1.0 / np.sqrt(d2)
    cos_e = np.clip(np.einsum("psk,pk->ps", v, aim) * inv, 0.0, 1.0)
    if nrm is None:
        cos_r = 1.0
    else:
        cos_r = np.clip(-np.einsum("psk,pk->ps", v, nrm) * inv, 0.0, 1.0)
    return cos_e * cos_r / d2
