"""The inner, exact solve: the best lamp outputs for a fixed geometry.

For fixed cones, doors and flaps the residuals r = M o − d are linear in the outputs o
(see :mod:`twin.plan.rows`), so the planner never searches for outputs:

* :func:`penalty_solve` minimises Σ (m_i φ(r_i))² within the output bounds (φ the hinge of
  each row's kind) by an active-set Newton iteration whose steps are bounded least-squares
  problems solved exactly (``scipy.optimize.lsq_linear``, BVLS). The objective is convex and
  piecewise quadratic; each step solves the quadratic of the current active set exactly, and a
  backtracking step keeps the objective decreasing. Used inside the geometric search, with
  hard rows weighted by :data:`HARD_WEIGHT`.
* :func:`exact_solve` meets the hard rows exactly: phase 1 finds whether they can be met at all
  (least hard violation); if so, phase 2 minimises the soft rows subject to the hard rows as
  linear constraints — a least-squares problem with inequality constraints (LSI), reduced to a
  least-distance problem and solved by non-negative least squares (Lawson & Hanson 1974,
  ch. 23), which is finite and exact. Soft hinge rows get slack variables.
* :func:`least_total` removes the remaining freedom: among all outputs with the same fitted
  residuals (lamps that can replace each other) it takes the least total output (an LP,
  ``scipy.optimize.linprog`` / HiGHS).

References
----------
C. L. Lawson, R. J. Hanson, "Solving Least Squares Problems", Prentice-Hall 1974, ch. 23.
P. B. Stark, R. L. Parker, "Bounded-variable least-squares", Comput. Stat. 10 (1995) 129-141.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import linprog, lsq_linear, nnls

from twin import native
from twin.plan.rows import EQ, GE, LE, RIDGE, Rows

#: the compiled box QP (twin/_native/plan.c) or None for numpy (tests set it to None)
_C = native.load("plan")

#: multiplier of hard rows when they are handled as penalties
HARD_WEIGHT = 1e3
#: a hard row counts as met when its (relative) violation is below this
HARD_TOL = 1e-7


def hinge(r: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """φ(r): r for EQ rows, min(r, 0) for GE rows, max(r, 0) for LE rows."""
    return np.where(kind == GE, np.minimum(r, 0.0), np.where(kind == LE, np.maximum(r, 0.0), r))


def _active(r: np.ndarray, kind: np.ndarray, on: np.ndarray) -> np.ndarray:
    return on & ((kind == EQ) | ((kind == GE) & (r < 0.0)) | ((kind == LE) & (r > 0.0)))


def penalty_solve(M: np.ndarray, d: np.ndarray, kind: np.ndarray, mult: np.ndarray,
                  x0: np.ndarray, lb: np.ndarray, ub: np.ndarray, max_iter: int = 60,
                  ) -> tuple[np.ndarray, float]:
    """argmin over lb ≤ x ≤ ub of F(x) = Σ (mult_i φ(r_i))², r = M x − d; returns (x, F).

    ``M`` (R, n), ``d`` (R,), ``kind`` (R,), ``mult`` (R,) ≥ 0, ``x0`` start (n,).
    """
    Mw, dw = M * mult[:, None], d * mult
    on = mult > 0
    x = np.clip(x0, lb, ub)
    if x.size == 0:
        r = Mw @ x - dw
        return x, float(np.sum(hinge(r, kind) ** 2))

    def value(x: np.ndarray) -> tuple[np.ndarray, float]:
        r = Mw @ x - dw
        return r, float(np.sum(hinge(r, kind) ** 2))

    r, f = value(x)
    act = _active(r, kind, on)
    for _ in range(max_iter):
        if not act.any():
            break
        step = _bounded_lsq(Mw[act], dw[act], lb, ub, x) - x
        dr = Mw @ step
        t = _line_search(r, dr, kind)
        xn = x + t * step
        rn, fn = value(xn)
        if fn > f:
            break
        act_n = _active(rn, kind, on)
        done = (t == 1.0 and np.array_equal(act_n, act)) or fn >= f * (1 - 1e-15)
        x, r, f, act = xn, rn, fn, act_n
        if done:
            break
    return x, f


def _bounded_lsq(M: np.ndarray, d: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                 x0: np.ndarray | None = None) -> np.ndarray:
    """argmin over lb ≤ x ≤ ub of ‖M x − d‖ (lb < ub), via the n × n normal equations and
    a primal active-set method warm-started from ``x0``; BVLS on failure."""
    G, c = M.T @ M, M.T @ d
    x = box_qp(G, c, lb, ub, lb if x0 is None else x0)
    if x is None:
        x = lsq_linear(M, d, bounds=(lb, ub), method="bvls").x
    return np.clip(x, lb, ub)


def box_qp(G: np.ndarray, c: np.ndarray, lb: np.ndarray, ub: np.ndarray, x0: np.ndarray,
           max_iter: int = 500) -> np.ndarray | None:
    """argmin over lb ≤ x ≤ ub of ½ xᵀG x − cᵀx for positive definite G (a primal active-set
    method: solve on the free variables, step back to the first bound crossed, free the bound
    variable whose multiplier has the wrong sign). None if it does not converge.

    The compiled kernel runs the same steps when it was built; this numpy code is the
    reference path."""
    if _C is not None:
        x = np.ascontiguousarray(np.clip(np.asarray(x0, float), lb, ub), np.float64)
        ok = _C.box_qp(np.ascontiguousarray(G, np.float64), np.ascontiguousarray(c, np.float64),
                       np.ascontiguousarray(lb, np.float64),
                       np.ascontiguousarray(ub, np.float64), x, len(c), int(max_iter))
        return x if ok else None
    return _box_qp_numpy(G, c, lb, ub, x0, max_iter)


def _box_qp_numpy(G: np.ndarray, c: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                  x0: np.ndarray, max_iter: int) -> np.ndarray | None:
    """:func:`box_qp` in numpy (the reference path)."""
    n = len(c)
    x = np.clip(np.asarray(x0, float), lb, ub)
    lo, hi = x <= lb, x >= ub
    hi &= ~lo
    free = ~(lo | hi)
    tol = 1e-13 * max(1.0, float(np.max(np.abs(c), initial=0.0)),
                      float(np.max(np.abs(G), initial=0.0)))
    for _ in range(max_iter):
        F = np.flatnonzero(free)
        if F.size:
            B = np.flatnonzero(~free)
            rhs = c[F] - G[np.ix_(F, B)] @ x[B]
            try:
                y = np.linalg.solve(G[np.ix_(F, F)], rhs)
            except np.linalg.LinAlgError:
                return None
            xf = x[F]
            out = (y < lb[F]) | (y > ub[F])
            if out.any():
                step = y - xf
                with np.errstate(divide="ignore", invalid="ignore"):
                    a_lo = np.where(step < 0, (lb[F] - xf) / step, np.inf)
                    a_hi = np.where(step > 0, (ub[F] - xf) / step, np.inf)
                a = np.minimum(a_lo, a_hi)
                j = int(np.argmin(a))
                x[F] = xf + min(max(float(a[j]), 0.0), 1.0) * step
                k = F[j]
                if a_lo[j] <= a_hi[j]:
                    x[k], lo[k] = lb[k], True
                else:
                    x[k], hi[k] = ub[k], True
                free[k] = False
                continue
            x[F] = y
        g = G @ x - c
        score = np.where(lo & (g < -tol), -g, 0.0) + np.where(hi & (g > tol), g, 0.0)
        if n == 0 or score.max() <= 0.0:
            return x
        k = int(np.argmax(score))
        free[k], lo[k], hi[k] = True, False, False
    return None


def _line_search(r: np.ndarray, dr: np.ndarray, kind: np.ndarray) -> float:
    """argmin over t in [0, 1] of Σ φ(r + t dr)², exactly.

    The derivative h(t) = Σ 2 φ(r_i + t dr_i) dr_i is continuous, non-decreasing and linear
    between the breakpoints t_i = −r_i/dr_i of the hinge rows, where a row enters or leaves
    its active side. Sweeping the breakpoints in (0, 1) in order with running sums
    a = Σ r_i dr_i, b = Σ dr_i² over the active rows gives h = a + b t on every piece; the
    minimiser is the root of the first piece that reaches h ≥ 0 (t = 1 if none does)."""
    if float(hinge(r + dr, kind) @ dr) <= 0.0:  # still descending at the full step
        return 1.0
    eq = kind == EQ
    hinge_ = ~eq & (dr != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tb = np.where(hinge_, -r / dr, np.inf)
    # active just after t = 0: EQ rows always; GE rows below zero, LE rows above (at t = 0+)
    side = np.where(kind == GE, -1.0, 1.0)
    val0 = side * r
    act = eq | (val0 > 0.0) | ((val0 == 0.0) & (side * dr > 0.0))
    a = float(r[act] @ dr[act])
    b = float(dr[act] @ dr[act])
    cut = np.flatnonzero((tb > 0.0) & (tb < 1.0))
    cut = cut[np.argsort(tb[cut], kind="stable")]
    # at its breakpoint a row toggles: leaving (−) if it was active at 0+, entering (+) else
    sign = np.where(act[cut], -1.0, 1.0)
    a_k = a + np.concatenate([[0.0], np.cumsum(sign * r[cut] * dr[cut])])
    b_k = b + np.concatenate([[0.0], np.cumsum(sign * dr[cut] ** 2)])
    ends = np.concatenate([tb[cut], [1.0]])
    h_end = a_k + b_k * ends  # h at the right end of each piece
    k = int(np.argmax(h_end > 0.0)) if (h_end > 0.0).any() else -1
    if k < 0:
        return 1.0
    start = 0.0 if k == 0 else float(ends[k - 1])
    if b_k[k] <= 0.0:
        return start
    return float(min(max(-a_k[k] / b_k[k], start), ends[k]))


def ldp(G: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """min ‖z‖ subject to G z ≥ h (least distance programming); None when infeasible.

    Lawson & Hanson (1974) ch. 23: solve the NNLS problem min ‖E u − f‖, u ≥ 0 with
    E = [Gᵀ; hᵀ], f = (0, …, 0, 1); with r = E u − f, z = −r[:n] / r[n]."""
    k, n = G.shape
    if k == 0:
        return np.zeros(n)
    scale = np.maximum(np.linalg.norm(G, axis=1), 1e-300)  # row scaling leaves the set alike
    G, h = G / scale[:, None], h / scale
    E = np.vstack([G.T, h[None, :]])
    f = np.zeros(n + 1)
    f[-1] = 1.0
    u, _ = nnls(E, f, maxiter=50 * (k + n + 1))
    r = E @ u - f
    if -r[-1] < 1e-12:
        return None
    return -r[:n] / r[-1]


def lsi(E: np.ndarray, f: np.ndarray, G: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """min ‖E x − f‖ subject to G x ≥ h, for ``E`` of full column rank; None if infeasible."""
    Q, R = np.linalg.qr(E)
    f1 = Q.T @ f
    R_inv = solve_triangular(R, np.eye(R.shape[0]))
    Gt = G @ R_inv
    z = ldp(Gt, h - Gt @ f1)
    return None if z is None else R_inv @ (z + f1)


def exact_solve(M: np.ndarray, d: np.ndarray, rows: Rows, x0: np.ndarray, lb: np.ndarray,
                ub: np.ndarray) -> tuple[np.ndarray, bool]:
    """Outputs meeting every hard row exactly and the soft rows best; (x, hard rows met).

    When the hard rows cannot all be met, the compromise minimises Σ soft φ² + HARD_WEIGHT² ·
    Σ hard φ² instead, and the second value is False."""
    kind, hard = rows.kind, rows.hard
    ridge = rows.owner == RIDGE
    if hard.any():
        x1, _ = penalty_solve(M, d, kind, (hard | ridge).astype(float), x0, lb, ub)
        worst = np.max(np.abs(hinge(M @ x1 - d, kind)[hard]))
        if worst > HARD_TOL:
            mult = np.where(hard, HARD_WEIGHT, 1.0)
            x, _ = penalty_solve(M, d, kind, mult, x1, lb, ub)
            return x, False
    x = _lsi_solve(M, d, rows, lb, ub)
    if x is None:  # numerically infeasible at the margin: keep the penalty answer
        mult = np.where(hard, HARD_WEIGHT, 1.0)
        x, _ = penalty_solve(M, d, kind, mult, x0, lb, ub)
        return x, bool(np.max(np.abs(hinge(M @ x - d, kind)[hard]), initial=0.0) <= HARD_TOL)
    return x, True


def _lsi_solve(M: np.ndarray, d: np.ndarray, rows: Rows, lb: np.ndarray, ub: np.ndarray,
               ) -> np.ndarray | None:
    n = M.shape[1]
    kind, hard = rows.kind, rows.hard
    soft_eq = ~hard & (kind == EQ)
    soft_h = np.flatnonzero(~hard & (kind != EQ))
    m = len(soft_h)
    E = np.zeros((int(soft_eq.sum()) + m, n + m))
    E[: soft_eq.sum(), :n] = M[soft_eq]
    E[soft_eq.sum():, n:] = np.eye(m)
    f = np.concatenate([d[soft_eq], np.zeros(m)])
    G_parts, h_parts = [], []
    for j, i in enumerate(soft_h):  # r_i + s_j ≥ 0 (GE) or −r_i + s_j ≥ 0 (LE)
        sgn = 1.0 if kind[i] == GE else -1.0
        g = np.zeros(n + m)
        g[:n] = sgn * M[i]
        g[n + j] = 1.0
        G_parts.append(g[None, :])
        h_parts.append([sgn * d[i]])
    hi = np.flatnonzero(hard)
    for sgn, sel in ((1.0, hi[kind[hi] != LE]), (-1.0, hi[kind[hi] != GE])):
        if len(sel):
            G_parts.append(np.hstack([sgn * M[sel], np.zeros((len(sel), m))]))
            h_parts.append(sgn * d[sel])
    eye = np.hstack([np.eye(n), np.zeros((n, m))])
    G_parts += [eye, -eye]
    h_parts += [lb, -ub]
    x = lsi(E, f, np.vstack(G_parts), np.concatenate([np.ravel(h) for h in h_parts]))
    return None if x is None else np.clip(x[:n], lb, ub)


def least_total(M: np.ndarray, d: np.ndarray, rows: Rows, x: np.ndarray, lb: np.ndarray,
                ub: np.ndarray, rel_tol: float = 1e-9) -> np.ndarray:
    """Among outputs with the same residuals on every row that counts, the least Σ output.

    The optimal set is x + N z with N the null space of the rows that are active at ``x``
    (equalities and violated hinges, without the ridge); the other rows must stay on their
    side. An LP over z; x is returned unchanged unless the total output really falls."""
    kind = rows.kind
    r = M @ x - d
    keep = rows.owner != RIDGE
    act = _active(r, kind, keep)
    if x.size == 0:
        return x
    Ma = M[act]
    if Ma.shape[0]:
        _, s, vt = np.linalg.svd(Ma, full_matrices=True)
        rank = int(np.sum(s > 1e-9 * (s[0] if s.size else 1.0)))
        N = vt[rank:].T
    else:
        N = np.eye(x.size)
    if N.shape[1] == 0:
        return x
    side = keep & ~act & (kind != EQ)
    sg = np.where(kind[side] == GE, -1.0, 1.0)  # GE: −(M N) z ≤ r ; LE: (M N) z ≤ −r
    A_ub = np.vstack([sg[:, None] * (M[side] @ N), N, -N])
    b_ub = np.concatenate([-sg * r[side], ub - x, x - lb])
    c = N.T @ np.ones(x.size)
    res = linprog(c, A_ub=A_ub, b_ub=np.maximum(b_ub, 0.0), bounds=(None, None),
                  method="highs")
    if res.status != 0 or c @ res.x > -rel_tol * max(1.0, float(np.sum(x))):
        return x
    return np.clip(x + N @ res.x, lb, ub)
