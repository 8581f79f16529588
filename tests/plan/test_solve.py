"""The inner solvers against independent answers: BVLS, a hand-solved QP, an LP corner."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from twin.plan.solve import _bounded_lsq, ldp, lsi


def test_box_qp_matches_scipy_bvls():
    rng = np.random.default_rng(0)
    for _ in range(200):
        m, n = int(rng.integers(3, 40)), int(rng.integers(1, 20))
        M = rng.normal(size=(m + n, n))
        d = 3 * rng.normal(size=m + n)
        lb = rng.uniform(-1, 0, n)
        ub = lb + rng.uniform(0.1, 2, n)
        a = _bounded_lsq(M, d, lb, ub, rng.uniform(lb, ub))
        b = lsq_linear(M, d, bounds=(lb, ub), method="bvls", tol=1e-14).x
        fa, fb = np.sum((M @ a - d) ** 2), np.sum((M @ b - d) ** 2)
        assert fa <= fb * (1 + 1e-10) + 1e-12
        assert np.all(a >= lb) and np.all(a <= ub)


def test_lsi_by_hand():
    # min (x − 2)² + (y − 2)² subject to x + y ≤ 2 → (1, 1); with x ≥ 1.5 → (1.5, 0.5)
    E, f = np.eye(2), np.array([2.0, 2.0])
    x = lsi(E, f, np.array([[-1.0, -1.0]]), np.array([-2.0]))
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-12)
    x = lsi(E, f, np.array([[-1.0, -1.0], [1.0, 0.0]]), np.array([-2.0, 1.5]))
    np.testing.assert_allclose(x, [1.5, 0.5], atol=1e-12)


def test_ldp_infeasible_is_none():
    # z ≥ 1 and −z ≥ 0 cannot both hold
    assert ldp(np.array([[1.0], [-1.0]]), np.array([1.0, 0.0])) is None
    assert ldp(np.array([[1.0]]), np.array([2.0])) == pytest.approx([2.0])


def test_line_search_is_the_exact_minimiser_along_the_step():
    """Against a dense grid of Σ φ(r + t dr)² on [0, 1] refined by golden section (an
    independent minimiser of the same convex function), over mixed EQ/GE/LE rows."""
    from scipy.optimize import minimize_scalar

    from twin.plan.solve import EQ, GE, LE, _line_search, hinge

    rng = np.random.default_rng(5)
    interior = 0
    for _ in range(300):
        n = int(rng.integers(1, 30))
        kind = rng.choice([EQ, GE, LE], n)
        r, dr = rng.normal(size=n), rng.normal(size=n) * rng.uniform(0.1, 3)
        dr[rng.random(n) < 0.1] = 0.0

        def f(t: float, r=r, dr=dr, kind=kind) -> float:
            return float(np.sum(hinge(r + t * dr, kind) ** 2))

        grid = np.linspace(0.0, 1.0, 2001)
        i = int(np.argmin([f(t) for t in grid]))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        ref = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12}).x if hi > lo else lo
        t = _line_search(r, dr, kind)
        assert 0.0 <= t <= 1.0
        assert f(t) <= min(f(ref), f(0.0), f(1.0)) + 1e-12 * max(1.0, f(0.0))
        interior += 0.0 < t < 1.0
    assert interior > 50  # most cases stop inside the step, where it matters


def test_box_qp_paths_agree():
    """The compiled box QP against its numpy reference and against BVLS (independent)."""
    import twin.plan.solve as solve

    if solve._C is None:
        pytest.skip("twin._native.plan is not built")
    rng = np.random.default_rng(8)
    bound = 0
    for _ in range(200):
        m, n = int(rng.integers(3, 40)), int(rng.integers(1, 30))
        M = rng.normal(size=(m + n, n))
        d = 3 * rng.normal(size=m + n)
        lb = rng.uniform(-1, 0, n)
        ub = lb + rng.uniform(0.1, 2, n)
        x0 = rng.uniform(lb, ub)
        G, c = M.T @ M, M.T @ d
        fast = solve.box_qp(G, c, lb, ub, x0)
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(solve, "_C", None)
            ref = solve.box_qp(G, c, lb, ub, x0)
        bv = lsq_linear(M, d, bounds=(lb, ub), method="bvls", tol=1e-14).x
        np.testing.assert_allclose(fast, ref, atol=1e-9)
        f_fast, f_bv = np.sum((M @ fast - d) ** 2), np.sum((M @ bv - d) ** 2)
        assert f_fast <= f_bv * (1 + 1e-10) + 1e-12
        bound += int(np.sum((fast <= lb) | (fast >= ub)))
    assert bound > 100  # the bounds were active, not just an unconstrained solve
