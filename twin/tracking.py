"""Tracking the rig's gains and ambient from sensor readings while it plays: a Kalman filter
(recursive least squares with forgetting) on x = (g_1 … g_L, A).

Notes
-----
Sensor s at the rig's present state reads z_s = A + Σ_l g_l H_sl + ε_s, with H_sl the
illuminance [lx] the twin predicts from lamp l at unit gain and ε_s ~ N(0, r_s²). Before each
update the covariance grows by Q = diag((q g_l)², (q A)²) — old evidence counts less as the
rig's state changes (the forgetting of recursive least squares). A sensor whose innovation
ν_s = z_s − ẑ_s exceeds :data:`GATE_SIGMA` standard deviations of S = H P Hᵀ + R is left out
of the update (it disagrees with the twin far beyond its uncertainty). The update is the
Kalman gain K = P Hᵀ S⁻¹, x ← x + K ν, P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ (Joseph form);
gains and ambient are then clipped at 0 (they are non-negative). Reference: Y. Bar-Shalom,
X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking and Navigation*, §5.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: innovations beyond this many standard deviations are left out
GATE_SIGMA = 4.0
#: relative process noise per update (forgetting)
FORGET = 0.03


@dataclass(frozen=True)
class GainState:
    """Estimate of the lamps' gains [1] and the ambient [lx]: ``x`` (L + 1,) and its
    covariance ``P``; ``lamps`` the lamp names in order."""

    lamps: tuple[str, ...]
    x: np.ndarray
    P: np.ndarray

    @property
    def gains(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.lamps, self.x[:-1], strict=True)}

    @property
    def ambient(self) -> float:
        return float(self.x[-1])

    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.P), 0.0))


@dataclass(frozen=True)
class Update:
    """One update: the new ``state``, each sensor's normalised innovation ``z_score`` [σ]
    and whether it was ``used`` (not gated out)."""

    state: GainState
    predicted: np.ndarray
    z_score: np.ndarray
    used: np.ndarray


def initial_state(lamps: tuple[str, ...], ambient: float, gain_std: float = 0.35,
                  ambient_std: float | None = None) -> GainState:
    """Gains 1 ± ``gain_std`` and the ambient ± ``ambient_std`` [lx] (default max(30 lx,
    the ambient))."""
    n = len(lamps)
    a_std = max(30.0, ambient) if ambient_std is None else ambient_std
    x = np.r_[np.ones(n), ambient]
    P = np.diag(np.r_[np.full(n, gain_std ** 2), a_std ** 2])
    return GainState(tuple(lamps), x, P)


def predict_readings(state: GainState, H: np.ndarray) -> np.ndarray:
    """ẑ = A + H g [lx] for H (S, L) [lx at unit gain]."""
    return state.x[-1] + H @ state.x[:-1]


def update(state: GainState, H: np.ndarray, z: np.ndarray, r: np.ndarray,
           forget: float = FORGET, gate: float = GATE_SIGMA) -> Update:
    """Fold readings ``z`` (S,) [lx] with standard deviations ``r`` (S,) [lx] into
    ``state`` (see the module Notes)."""
    n = len(state.x)
    Hx = np.column_stack([H, np.ones(len(z))])
    P = state.P + np.diag((forget * np.maximum(np.abs(state.x), 1e-3)) ** 2)
    zhat = Hx @ state.x
    S = Hx @ P @ Hx.T + np.diag(r ** 2)
    nu = z - zhat
    zs = nu / np.sqrt(np.maximum(np.diag(S), 1e-300))
    used = np.abs(zs) <= gate
    if not used.any():
        return Update(GainState(state.lamps, state.x.copy(), P), zhat, zs, used)
    Hu, Ru = Hx[used], np.diag(r[used] ** 2)
    Su = Hu @ P @ Hu.T + Ru
    K = np.linalg.solve(Su, Hu @ P).T
    x = state.x + K @ nu[used]
    ikh = np.eye(n) - K @ Hu
    P = ikh @ P @ ikh.T + K @ Ru @ K.T
    x = np.maximum(x, 0.0)
    return Update(GainState(state.lamps, x, 0.5 * (P + P.T)), zhat, zs, used)


def evidence_std(rows: np.ndarray) -> np.ndarray:
    """(n,) the standard deviation each parameter of x would have from the readings alone
    (no prior, no forgetting): √diag((AᵀA)⁻¹) for the weighted rows A (M, n) = [H, 1]/r of
    every reading folded in; inf for a parameter the readings do not determine — one with a
    share above 10⁻³ in a direction AᵀA does not span (eigenvalues below 10⁻¹² of the
    largest), e.g. the gains of L lamps from fewer than L + 1 sensors at one setting, where
    only the light at each sensor is fixed, not each lamp's share of it."""
    n = rows.shape[1] if rows.ndim == 2 else 0
    if rows.size == 0:
        return np.full(n, np.inf)
    w, V = np.linalg.eigh(rows.T @ rows)
    keep = w > max(float(w.max()), 1e-300) * 1e-12
    leak = np.sum(V[:, ~keep] ** 2, axis=1)
    var = (V[:, keep] ** 2) @ (1.0 / w[keep])
    return np.where(leak > 1e-6, np.inf, np.sqrt(var))
