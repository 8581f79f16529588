"""Numerical stability at the extremes: never NaN, inf or negative light from valid input."""

import math

import numpy as np
import pytest

from twin.lamp import cone_factor, flap_factor, warn_factor
from twin.prediction import predict
from twin.reflect import blinn_specular, halfway, lobe, phong_specular
from twin.scene import Doors, Flaps, Lamp, Material, Scene, Target

C_VALUES = [0.0, 1e-12, 0.5, 1.0, 10.0, 1e3, 1e6]


def sane(p) -> None:
    for arr in (p.lux, p.rgb, p.per_lamp):
        assert np.all(np.isfinite(arr)), arr
        assert np.all(arr >= 0.0), arr


def ring_targets(d: float = 1.0, n: int = 36) -> tuple[Target, ...]:
    """Targets on a circle through the lamp's axis, every 10°, facing the lamp."""
    out = []
    for i in range(n):
        a = math.radians(10.0 * i)
        p = (d * math.sin(a), 0.0, -d * math.cos(a))
        out.append(Target(name=f"t{i}", position=p, normal=tuple(-x for x in p)))
    return tuple(out)


@pytest.mark.parametrize("c", C_VALUES)
def test_concentration_from_zero_to_a_million(c):
    lamp = Lamp(name="L", position=(0, 0, 0), aim=(0, 0, -1), intensity_cd=1e3, concentration=c)
    p = predict(Scene(lamps=(lamp,), targets=ring_targets()))
    sane(p)
    assert p.lux[0] == pytest.approx(1e3)  # on the axis cos^c 0 = 1 for every c
    # 10° off the axis, facing the lamp at 1 m: E = I0 cos^c(10°), however small
    assert p.lux[1] == pytest.approx(1e3 * math.cos(math.radians(10.0)) ** c, rel=1e-9)
    assert np.all(np.diff(p.lux[:19]) <= 1e-12 * p.lux[0])  # never rises away from the axis


def test_warn_factor_values_at_huge_c_are_exact_where_representable():
    cg = np.cos(np.radians([0.0, 0.01, 1.0, 89.999, 90.0, 135.0, 180.0]))
    v = warn_factor(cg, 1e6)
    want = [math.exp(1e6 * math.log(x)) if x > 0 else 0.0 for x in cg]
    assert v[0] == 1.0
    np.testing.assert_allclose(v, want, rtol=1e-6, atol=0.0)
    assert v[2] > 0.0 and np.all(v[3:] == 0.0)  # 1°: 7e-67; 89.999°: underflows to 0
    assert np.all(np.isfinite(warn_factor(cg, 0.0))) and np.all(warn_factor(cg, 0.0) == 1.0)


@pytest.mark.parametrize("n_s", [0.0, 1.0, 1e3, 1e6, math.inf])
def test_specular_exponent_extremes(n_s):
    n = np.array([0.0, 0.0, 1.0])
    light = np.array([math.sin(0.3), 0.0, math.cos(0.3)])
    mirror_view = np.array([-math.sin(0.3), 0.0, math.cos(0.3)])
    off_view = np.array([-math.sin(0.5), 0.0, math.cos(0.5)])
    on = blinn_specular(n, light, mirror_view, n_s)
    off = blinn_specular(n, light, off_view, n_s)
    assert on == pytest.approx(1.0)  # H = N exactly at the mirror direction
    assert 0.0 <= off <= 1.0 and np.isfinite(off)
    if n_s == math.inf:
        assert off == 0.0
    if n_s == 0.0:
        assert off == 1.0
    assert np.isfinite(phong_specular(n, light, off_view, n_s))


def test_halfway_undefined_when_view_opposes_light():
    light = np.array([0.0, 0.0, 1.0])
    h, ok = halfway(light, -light)
    assert not ok and np.all(np.isfinite(h))
    assert blinn_specular(light, light, -light, 10.0) == 0.0
    assert lobe(np.array([-1.0, 0.0, 1.0]), math.inf).tolist() == [0.0, 0.0, 1.0]


@pytest.mark.parametrize("offset", [0.0, 1e-9, 1e-300])
@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_target_at_or_next_to_the_lamp(offset, radius):
    lamp = Lamp(name="L", position=(1.0, 2.0, 3.0), aim=(0, 0, -1), intensity_cd=1e4,
                concentration=1.0, radius_m=radius, cone=math.radians(30.0),
                doors=Doors(x_min=-0.5, x_max=0.5))
    t = Target(name="t", position=(1.0, 2.0, 3.0 - offset), normal=(0.0, 0.0, 1.0))
    p = predict(Scene(lamps=(lamp,), targets=(t,)))
    sane(p)
    if radius > 0:
        assert p.lux[0] == pytest.approx(1e4 / (radius ** 2 + offset ** 2))


def test_distance_of_a_million_metres():
    lamp = Lamp(name="L", position=(0, 0, 1e6), aim=(0, 0, -1), intensity_cd=1e5,
                concentration=3.0, cone=math.radians(1.0))
    far = Target(name="far", position=(0.0, 0.0, 0.0))
    farther = Target(name="farther", position=(1e6, 1e6, -1e6))
    p = predict(Scene(lamps=(lamp,), targets=(far, farther)))
    sane(p)
    assert p.lux[0] == pytest.approx(1e5 / 1e12)
    assert p.lux[1] == 0.0


@pytest.mark.parametrize("cone_deg", [0.0, 1e-9, 90.0, 179.999, 180.0])
def test_cone_half_angles_zero_to_180(cone_deg):
    lamp = Lamp(name="L", position=(0, 0, 0), aim=(0, 0, -1), intensity_cd=1e3,
                concentration=0.0, cone=math.radians(cone_deg))
    p = predict(Scene(lamps=(lamp,), targets=ring_targets()))
    sane(p)
    lit = p.lux > 0
    if cone_deg == 180.0:
        assert lit.all()  # a bare bulb with a full cone lights everything around it
    if cone_deg < 1e-6:
        assert lit.sum() <= 1 and not lit[1:].any()
    f = cone_factor(np.array([1.0, 0.0, -1.0]), math.radians(cone_deg))
    assert np.all(np.isfinite(f))


@pytest.mark.parametrize("soft", [0.0, 0.01])
def test_zero_width_flaps(soft):
    lamp = Lamp(name="L", position=(0, 0, 0), aim=(0, 0, -1), intensity_cd=1e3,
                flaps=Flaps(x_min=0.0, x_max=0.0, y_min=0.0, y_max=0.0, soft_m=soft),
                doors=Doors(x_min=0.0, x_max=0.0, soft=soft))
    p = predict(Scene(lamps=(lamp,), targets=ring_targets()))
    sane(p)
    assert np.all(p.lux[1:] == 0.0)  # nothing off the axis gets through
    v = flap_factor(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(6), soft)
    assert np.all(np.isfinite(v))


def test_reflected_luminance_is_finite_with_a_viewer_opposite_the_lamp():
    lamp = Lamp(name="L", position=(0, 0, 1), aim=(0, 0, -1), intensity_cd=1e3)
    t = Target(name="t", position=(0, 0, 0), viewer=(0.0, 0.0, -1.0),
               material=Material(k_s=1.0, n_s=math.inf))
    t2 = Target(name="t2", position=(0, 0, 0), viewer=(0.0, 0.0, 1.0),
                material=Material(k_s=0.5, n_s=1e6))
    p = predict(Scene(lamps=(lamp,), targets=(t, t2)))
    assert np.all(np.isfinite(p.luminance)) and np.all(p.luminance >= 0)
    assert np.all(p.luminance[0] == 0.0)  # viewer behind the surface
    # viewer straight above, lamp straight above: mirror-aligned, k_d E/π + k_s E⊥/π
    np.testing.assert_allclose(p.luminance[1], (0.8 * 1e3 + 0.5 * 1e3) / math.pi)


def test_far_targets_agree_on_both_kernels_by_hand_without_warnings(monkeypatch):
    """Targets from 1e100 m to 1e300 m below a bare bulb and a Warn lamp (both aimed down):
    E = I0 / h² on the axis (cos^c 0 = 1) while h² is a float, 0 once it underflows; the
    numpy kernel forms h² scale-aware (no overflow warning), the C kernel's products
    overflow to +inf silently: the same numbers either way."""
    import warnings

    import twin.direct as direct
    from twin import native

    compiled = native.load("warn", packed_k=direct.PACKED_K)
    if compiled is None:
        pytest.skip("twin._native.warn is not built (or LAMPRIG_NATIVE=off)")
    lamps = [Lamp(name="bulb", position=(0, 0, 0), aim=(0, 0, -1), intensity_cd=1e3,
                  concentration=0.0),
             Lamp(name="warn", position=(0, 0, 0), aim=(0, 0, -1), intensity_cd=1e3,
                  concentration=40.0, cone=math.radians(30.0))]
    h = np.array([3.0, 1e100, 1e150, 1e153, 7e153, 1.2e154, 1.4e154, 1e200, 1e300])
    p = np.column_stack([np.zeros_like(h), np.zeros_like(h), -h])
    got = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow (or any) RuntimeWarning fails
        for name, mod in (("numpy", None), ("c", compiled)):
            monkeypatch.setattr(direct, "_C", mod)
            got[name] = direct.unit_contributions(p, None, direct.pack_lamps(lamps))
    with np.errstate(over="ignore"):
        want = 1e3 / (h * h)  # by hand; +inf squares give 0
    for name, e in got.items():
        assert np.all(np.isfinite(e)) and np.all(e >= 0.0), (name, e)
        np.testing.assert_allclose(e, np.column_stack([want, want]), rtol=1e-12, atol=0.0,
                                   err_msg=name)
    assert np.count_nonzero(got["numpy"][:, 0]) == 6  # through 1.2e154 m: light to compare
    assert np.all(got["numpy"][-3:] == 0.0) and np.all(got["c"][-3:] == 0.0)
