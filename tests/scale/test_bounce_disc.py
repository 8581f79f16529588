"""The compiled gather's concentric disc (twin/_native/bounce.c: disc_point2, the points the
path directions are built from): its cos and sin are polynomials on [-π/4, π/4], not libm's,
so they are checked here against math.cos/math.sin over that whole range, at both ends and
at 0, and the disc points against the numpy reference twin.sampling.concentric_disc with its
edge cases (the centre, ax = 0, the corners)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import twin.bounce_native as bounce_native
from twin.sampling import concentric_disc

pytestmark = pytest.mark.skipif(bounce_native.compiled() is None,
                                reason="twin._native.bounce is not built")


def _disc(uv) -> np.ndarray:
    uv = np.ascontiguousarray(uv, np.float64).reshape(-1, 2)
    xy = np.empty_like(uv)
    bounce_native.compiled().disc_points(uv, xy)
    return xy


def _ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """|got − want| in units of the last place of want (of the smallest normal near 0)."""
    unit = np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
    return np.abs(got - want) / unit


#: a dense grid over one side of the square: 2·10⁵ angles from −π/4 to π/4, both ends
_GRID = np.linspace(-0.5, 0.5, 200_001)


@pytest.mark.parametrize("side", ["x", "y"])
def test_polynomial_sin_cos_within_an_ulp_of_libm_over_the_whole_quarter(side):
    # side x: ax = 0.5 > |ay|, phi = π/4 ay/ax, (x, y) = ax (cos phi, sin phi); side y:
    # ay = 0.5 ≥ |ax|, phi = π/2 − θ with θ = π/4 ax/ay, (x, y) = ay (sin θ, cos θ)
    half = np.full(len(_GRID), 0.75)  # 2·0.75 − 1 = 0.5 exactly
    other = (_GRID + 1.0) / 2.0  # 2·other − 1 = _GRID exactly
    uv = np.column_stack([half, other] if side == "x" else [other, half])
    a = 2.0 * uv - 1.0
    xy = _disc(uv) / 0.5  # exact: the unit-disc cos and sin of each point
    if side == "x":
        big = np.abs(a[:, 0]) > np.abs(a[:, 1])  # the ends |ay| = 0.5 fall to side y
        th = np.array([0.25 * math.pi * v / 0.5 for v in a[big, 1]])
        cos, sin = xy[big, 0], xy[big, 1]
    else:
        th = np.array([0.25 * math.pi * v / 0.5 for v in a[:, 0]])
        sin, cos = xy[:, 0], xy[:, 1]
    assert len(th) > 199_000 and th.min() < -0.785 and th.max() > 0.785  # the whole range
    want_c = np.array([math.cos(t) for t in th])
    want_s = np.array([math.sin(t) for t in th])
    ec, es = _ulps(cos, want_c), _ulps(sin, want_s)
    assert ec.max() <= 1.0 and es.max() <= 1.0, (ec.max(), es.max())
    assert (ec == 0).mean() > 0.7 and (es == 0).mean() > 0.7  # mostly the very same double
    if side == "y":  # the ends θ = ±π/4 exactly (|ax| = |ay|: this side)
        for t in (-0.25 * math.pi, 0.25 * math.pi):
            k = int(np.flatnonzero(th == t)[0])
            assert abs(sin[k] - math.sin(t)) <= np.spacing(abs(math.sin(t)))
            assert abs(cos[k] - math.cos(t)) <= np.spacing(abs(math.cos(t)))


def test_angle_zero_and_signed_zeros():
    # phi = 0: (r, 0) exactly, the zero's sign as numpy's r sin(±0)
    xy = _disc([[0.75, 0.5], [0.25, 0.5], [0.5, 0.75], [0.5, 0.25]])
    ref = concentric_disc(np.array([[0.75, 0.5], [0.25, 0.5]]))
    assert xy[0].tolist() == [0.5, 0.0] and xy[1].tolist() == [-0.5, 0.0]
    assert np.array_equal(np.signbit(xy[:2]), np.signbit(ref))
    # ax = 0: (0, r) (numpy: r cos(fl(π/2)) = 3e-17 r, the rounding of π/2)
    assert xy[2].tolist() == [0.0, 0.5] and xy[3].tolist() == [0.0, -0.5]


def test_edge_cases_as_the_numpy_reference():
    uv = np.array([[0.5, 0.5],  # the centre: ax = ay = 0
                   [0.5, 0.9], [0.5, 0.0],  # ax = 0
                   [0.0, 0.0], [0.0, 0.5], [0.5 - 2**-53, 0.5],  # corner, edge, tiny ax
                   [0.0, 1.0 - 2**-53], [1.0 - 2**-53, 0.0]])  # the other corners
    xy, ref = _disc(uv), concentric_disc(uv)
    assert xy[0].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(xy, ref, rtol=0, atol=4e-16)
    np.testing.assert_allclose(np.hypot(xy[:, 0], xy[:, 1]), np.abs(np.where(
        np.abs(2 * uv[:, 0] - 1) > np.abs(2 * uv[:, 1] - 1), 2 * uv[:, 0] - 1,
        2 * uv[:, 1] - 1)), rtol=2e-16, atol=0)  # radius r: the map keeps stratification


def test_random_points_as_the_numpy_reference_and_the_same_in_any_batch():
    uv = np.random.default_rng(17).random((20_001, 2))  # odd: a lone last point
    xy, ref = _disc(uv), concentric_disc(uv)
    d = np.abs(xy - ref)
    assert d.max() <= 4e-16 and (d == 0).mean() > 0.5, (d.max(), (d == 0).mean())
    # two points at a time, or one alone (the other lane idle): the same bits
    alone = np.concatenate([_disc(uv[i:i + 1]) for i in range(0, 301)])
    shifted = _disc(uv[1:302])  # every pair split the other way
    assert np.array_equal(alone.view(np.uint64), xy[:301].view(np.uint64))
    assert np.array_equal(shifted.view(np.uint64), xy[1:302].view(np.uint64))
