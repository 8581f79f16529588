"""cos^c γ for a whole Warn exponent c by multiplication (twin.lamp.whole_power, the C kernel's
twin_warn_ipow), any other c by exp(c log cos γ): hand-derived numbers on both kernels, the
extremes, the bound between the two rules, and the two kernels against each other."""

import math
import warnings
from fractions import Fraction

import numpy as np
import pytest

import twin.direct as kernel
from twin import native
from twin.direct import pack_lamps, unit_contributions
from twin.lamp import INT_C_MAX, warn_factor, whole_power
from twin.scene import Lamp

I0 = 1000.0
#: the double above √3, whose square + 1 rounds to 4: |d| = 2 at z = 1, cos γ = 0.5 exactly
ROOT3_UP = float(np.nextafter(math.sqrt(3.0), 2.0))
#: the double nearest √7, whose square + 9 rounds to 16: |d| = 4 at z = 3, cos γ = 0.75
ROOT7 = math.sqrt(7.0)


def down(c: float) -> Lamp:
    return Lamp(name="L", position=(0.0, 0.0, 0.0), aim=(0.0, 0.0, -1.0), intensity_cd=I0,
                concentration=c)


def e_at(c: float, points) -> np.ndarray:
    """Illuminance [lx] at normal incidence (normals None) of one lamp of exponent c."""
    return unit_contributions(np.asarray(points, float), None, pack_lamps([down(c)]))[:, 0]


def test_the_exact_geometry_gives_exact_cosines():
    assert ROOT3_UP * ROOT3_UP + 1.0 == 4.0 and ROOT7 * ROOT7 + 9.0 == 16.0


# ------------------------------------------------------------- both kernels, exact numbers

@pytest.mark.parametrize("c", [1, 2, 3, 7, 40, 1023, 1024])
def test_sixty_degrees_is_a_power_of_two_exactly(c):
    # cos γ = 0.5 at |d| = 2: E = I0/4 · 2^−c = 250 · 2^−c, exact down to 2^−1024 (subnormal);
    # exp(c log 0.5) misses it by an ulp or more for c = 3, 7, 1023, 1024
    got = e_at(float(c), [(0.0, ROOT3_UP, -1.0)])[0]
    assert got == 250.0 * 2.0 ** -c
    assert got > 0.0


@pytest.mark.parametrize("c", [1, 2, 3, 7, 33])
def test_a_cosine_of_three_quarters_is_exact(c):
    # cos γ = 0.75 at |d| = 4: E = I0/16 · 3^c / 4^c = 62.5 · 3^c / 4^c, exact while 3^c < 2^53
    got = e_at(float(c), [(0.0, ROOT7, -3.0)])[0]
    assert got == float(Fraction(125, 2) * Fraction(3, 4) ** c)


def test_extremes_underflow_to_zero_cleanly():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an underflow (or any) RuntimeWarning fails
        # γ within 1e-300 rad of 90°: cos γ = 1e-300 (z = 1e-300 at |d| = 1)
        tiny = [(0.0, 1.0, -1e-300), (0.0, 1.0, -5e-324), (0.0, 1.0, 0.0), (0.0, 1.0, 0.5)]
        c1 = e_at(1.0, tiny)
        big = e_at(float(INT_C_MAX), tiny)
    assert c1[0] == pytest.approx(I0 * 1e-300, rel=1e-15) and c1[1] == I0 * 5e-324
    assert c1[2] == 0.0 and c1[3] == 0.0  # at 90° and behind the lamp: nothing
    assert np.all(big == 0.0)
    assert np.all(np.isfinite(c1)) and np.all(c1 >= 0.0)


def test_near_the_axis_the_whole_power_follows_cos_to_the_1024():
    # c = 1024 over 0 … 2° in 1e-3° steps at |d| = 1: E = I0 cos^1024 γ, from exactly I0
    g = np.radians(np.arange(0.0, 2.0, 1e-3))
    got = e_at(1024.0, np.column_stack([np.zeros_like(g), np.sin(g), -np.cos(g)]))
    assert got[0] == I0 and got[-1] < 0.6 * I0
    np.testing.assert_allclose(got, I0 * np.cos(g) ** 1024, rtol=5e-13, atol=0.0)


@pytest.mark.parametrize("c", [1.5, 2.5, 1e-3, 1025.0, 3.0 + 2.0 ** -50])
def test_a_fractional_or_large_exponent_is_still_cos_to_the_c(c):
    # cos γ = 0.5: E = 250 · 0.5^c by hand (1.5 gives 250 · 2^−1.5, not 2^−1 or 2^−2)
    got = e_at(c, [(0.0, ROOT3_UP, -1.0)])[0]
    assert got == pytest.approx(250.0 * 2.0 ** -c, rel=1e-12)


def test_on_the_axis_and_behind_every_c():
    for c in (0.0, 1.0, 2.0, 1024.0, 1025.0, 2.5, math.inf):
        on, behind = e_at(c, [(0.0, 0.0, -2.0), (0.0, 0.0, 2.0)])
        assert on == I0 / 4.0, c
        assert behind == (I0 / 4.0 if c == 0.0 else 0.0), c


# ------------------------------------------------------------------ the numpy rule alone

def test_warn_factor_by_hand():
    cg = np.array([0.5, 0.75, 1.0, 0.0, -0.5, -1.0])
    for c, want in ((1, [0.5, 0.75, 1, 0, 0, 0]), (2, [0.25, 0.5625, 1, 0, 0, 0]),
                    (3, [0.125, 0.421875, 1, 0, 0, 0]), (7, [2 ** -7, 2187 / 16384, 1, 0, 0, 0])):
        np.testing.assert_array_equal(warn_factor(cg, float(c)), want)
    assert warn_factor(np.array([0.5]), 1024.0)[0] == 2.0 ** -1024  # subnormal, exact
    assert warn_factor(np.array([1.0 - 2.0 ** -53]), 1024.0)[0] == 1.0 - 2.0 ** -43
    # every double from 1 down to 1 − 4000·2^−53: cos^1024 never rises as γ grows
    near = warn_factor(1.0 - np.arange(4001) * 2.0 ** -53, 1024.0)
    assert near[0] == 1.0 and np.all(np.diff(near) <= 0.0) and near[-1] < 1.0 - 2.0 ** -32
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = warn_factor(np.array([1e-300, 5e-324, 1e-160, 1e-170]),
                        np.array([1024.0, 1.0, 2.0, 2.0]))
    assert v[0] == 0.0 and v[1] == 5e-324 and v[3] == 0.0  # 1e-340 underflows to 0
    assert v[2] == pytest.approx(1e-320, rel=1e-3)  # a subnormal (to ~4 digits)
    assert np.all(warn_factor(cg, 0.0) == 1.0)
    assert warn_factor(np.array([0.25]), 1.5)[0] == pytest.approx(0.125, rel=1e-15)


def test_mixed_exponents_match_one_at_a_time():
    # per-element c (the numpy kernel's pairs): whole, fractional, 0 and inf side by side
    rng = np.random.default_rng(5)
    cg = rng.uniform(-0.2, 1.0, 400)
    cs = np.array([1.0, 2.0, 5.0, 64.0, 1024.0, 1025.0, 3.7, 0.0, math.inf, 0.5])
    c = cs[np.arange(400) % len(cs)]
    got = warn_factor(cg, c)
    one = np.array([warn_factor(cg[k:k + 1], c[k])[0] for k in range(400)])
    np.testing.assert_array_equal(got, one)
    assert np.count_nonzero(got) > 200


@pytest.mark.parametrize("n", [1, 2, 3, 7, 64, 255, 1000, 1024])
def test_whole_power_is_within_its_error_bound_of_the_exact_power(n):
    # against the exact rational b^n, correctly rounded: ≤ n ulp (measured: c/2 … c)
    rng = np.random.default_rng(n)
    b = np.exp(-rng.uniform(0.0, 700.0 / n, 60))  # results down to e^−700 (normal numbers)
    got = whole_power(b, n)
    exact = np.array([float(Fraction(x) ** n) for x in b])
    np.testing.assert_allclose(got, exact, rtol=n * 2.0 ** -52, atol=0.0)
    assert np.all(exact > 0.0)


# ------------------------------------------------------------- the two kernels, side by side

def test_the_compiled_and_numpy_kernels_agree_on_whole_exponents(kernel_path, monkeypatch):
    if kernel_path == "numpy":
        pytest.skip("compared in the c run")
    compiled = native.load("warn", packed_k=kernel.PACKED_K)
    rng = np.random.default_rng(3)
    cs = [1.0, 2.0, 3.0, 5.0, 64.0, 1023.0, 1024.0, 1025.0, 3.7, 1024.5]
    lamps = [Lamp(name=f"l{i}", position=(0.0, 0.0, 3.0), intensity_cd=I0, concentration=c,
                  aim=(*map(float, rng.normal(0.0, 0.3, 2)), -1.0))
             for i, c in enumerate(cs)]
    pack = pack_lamps(lamps)
    p = np.column_stack([rng.uniform(-3, 3, 5000), rng.uniform(-3, 3, 5000), np.zeros(5000)])
    nrm = np.tile([0.0, 0.0, 1.0], (5000, 1))
    got = {}
    for name, mod in (("numpy", None), ("c", compiled)):
        monkeypatch.setattr(kernel, "_C", mod)
        got[name] = unit_contributions(p, nrm, pack)
    a, b = got["c"], got["numpy"]
    for j, c in enumerate(cs):
        lit = (a[:, j] > 0.0) | (b[:, j] > 0.0)
        assert lit.sum() > 2000, c  # light to compare
        # the same products in the same order: to the ulp for a whole c ≤ INT_C_MAX (a bound
        # that differed would leave one kernel on exp + log: ~1e-14 apart); exp + log else
        tol = 4e-16 if c == int(c) and c <= INT_C_MAX else 1e-12
        np.testing.assert_allclose(a[lit, j], b[lit, j], rtol=tol, atol=0.0, err_msg=str(c))
