"""The exact penumbra oracle (penumbra_exact.py) against closed forms it does not use: the
whole disc, a bisected disc, and far away the unweighted areas of a disc segment and a lens."""

import numpy as np
import pytest

from tests.geometry.penumbra_exact import (
    disc_integral,
    lens_fraction,
    polygon_radius,
    segment_fraction,
)

A = 0.3


def _lines(n, seed):
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, n)
    return rng.uniform(-0.6, 0.6, (n, 2)), np.column_stack([np.cos(ang), np.sin(ang)])


def test_a_line_outside_the_disc_leaves_all_or_nothing():
    rel, u = _lines(20, 1)
    # the chord integral over the whole disc is the closed form of the off-axis disc
    assert np.allclose(segment_fraction(A, 1.3, rel, u, np.full(20, -A)), 1.0, rtol=0,
                       atol=1e-12)
    assert np.all(segment_fraction(A, 1.3, rel, u, np.full(20, A)) == 0.0)


def test_a_line_through_the_centre_halves_the_disc_seen_from_the_axis():
    _, u = _lines(8, 2)
    assert np.allclose(segment_fraction(A, 0.7, np.zeros((8, 2)), u, np.zeros(8)), 0.5,
                       rtol=0, atol=1e-13)


def test_far_away_the_weights_are_uniform_and_the_areas_closed_form():
    rel, u = _lines(6, 3)
    s = np.array([-0.25, -0.1, 0.0, 0.12, 0.2, 0.29])
    seg = (A * A * np.arccos(s / A) - s * np.sqrt(A * A - s * s)) / (np.pi * A * A)
    assert np.allclose(segment_fraction(A, 1e4, rel, u, s), seg, rtol=1e-6, atol=1e-9)
    rng = np.random.default_rng(4)
    b = np.array([0.1, 0.2, 0.3, 0.45, 0.05, 0.25])
    d = np.array([0.25, 0.15, 0.4, 0.3, 0.1, 0.0])
    ang = rng.uniform(0, 2 * np.pi, 6)
    m = d[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    lens = []
    for bb, dd in zip(b, d, strict=True):
        if dd <= abs(A - bb):
            lens.append(np.pi * min(A, bb) ** 2)
            continue
        k = np.sqrt((-dd + A + bb) * (dd + A - bb) * (dd - A + bb) * (dd + A + bb))
        lens.append(A * A * np.arccos((dd * dd + A * A - bb * bb) / (2 * dd * A))
                    + bb * bb * np.arccos((dd * dd + bb * bb - A * A) / (2 * dd * bb)) - k / 2)
    assert np.allclose(lens_fraction(A, 1e4, rel, m, b), np.array(lens) / (np.pi * A * A),
                       rtol=1e-6, atol=1e-9)


def test_lens_against_a_dense_grid_up_close():
    """Near the lamp the weights matter: a 2000 × 2000 midpoint grid of the kernel."""
    h, rel, m, b = 0.5, np.array([[0.2, -0.1]]), np.array([[0.15, 0.1]]), 0.2
    x = (np.arange(2000) + 0.5) / 2000 * 2 * A - A
    gx, gy = np.meshgrid(x, x)
    inside = gx ** 2 + gy ** 2 <= A * A
    w = h * h / (h * h + (gx - rel[0, 0]) ** 2 + (gy - rel[0, 1]) ** 2) ** 2
    occ = (gx - m[0, 0]) ** 2 + (gy - m[0, 1]) ** 2 <= b * b
    grid = (w * inside * occ).sum() / (w * inside).sum()
    assert lens_fraction(A, h, rel, m, np.array([b]))[0] == pytest.approx(grid, abs=2e-4)
    cell = (2 * A / 2000) ** 2
    assert disc_integral(A, h, np.hypot(*rel[0])) == pytest.approx((w * inside).sum() * cell,
                                                                  rel=2e-4)


def test_polygon_radius_keeps_the_area():
    n = 256
    area = 0.5 * n * np.sin(2 * np.pi / n)  # of the polygon with vertices on the unit circle
    assert np.pi * polygon_radius(1.0, n) ** 2 == pytest.approx(area, rel=1e-14)
