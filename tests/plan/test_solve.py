"""The inner solvers against independent answers: BVLS, a hand-solved QP, an LP corner."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from twin.plan.solve import _bounded_lsq, ldp, lsi


def box_problems(seed: int, count: int = 200):
    """Random bounded least-squares problems (M, d, lb, ub, x0)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        m, n = int(rng.integers(3, 40)), int(rng.integers(1, 30))
        lb = rng.uniform(-1, 0, n)
        ub = lb + rng.uniform(0.1, 2, n)
        yield rng.normal(size=(m + n, n)), 3 * rng.normal(size=m + n), lb, ub, \
            rng.uniform(lb, ub)


@pytest.mark.parametrize("path", ["c", "numpy"])
def test_box_qp_matches_scipy_bvls(path, monkeypatch):
    """Both paths of the box QP against BVLS (independent); the compiled one also against
    the numpy reference, step for step."""
    import twin.plan.solve as solve

    compiled = solve._C
    if path == "c" and compiled is None:
        pytest.skip("twin._native.plan is not built")
    monkeypatch.setattr(solve, "_C", compiled if path == "c" else None)
    bound = 0
    for M, d, lb, ub, x0 in box_problems(0):
        a = _bounded_lsq(M, d, lb, ub, x0)
        b = lsq_linear(M, d, bounds=(lb, ub), method="bvls", tol=1e-14).x
        fa, fb = np.sum((M @ a - d) ** 2), np.sum((M @ b - d) ** 2)
        assert fa <= fb * (1 + 1e-10) + 1e-12
        assert np.all(a >= lb) and np.all(a <= ub)
        bound += int(np.sum((a <= lb) | (a >= ub)))
        if path == "c":
            G, c = M.T @ M, M.T @ d
            fast = solve.box_qp(G, c, lb, ub, x0)
            monkeypatch.setattr(solve, "_C", None)
            np.testing.assert_allclose(fast, solve.box_qp(G, c, lb, ub, x0), atol=1e-9)
            monkeypatch.setattr(solve, "_C", compiled)
    assert bound > 100  # the bounds were active, not just an unconstrained solve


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
