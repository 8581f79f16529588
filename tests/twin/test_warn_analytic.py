"""The direct Warn model against hand-derived closed forms (GUIDE §2)."""

import math

import numpy as np
import pytest

from twin.prediction import predict
from twin.scene import DimmerCurve, Doors, Flaps, Lamp, Scene, Target

REL = 1e-12  # closed forms evaluated in float64: agreement to rounding


def down_lamp(**kw) -> Lamp:
    base = dict(name="L", position=(0.0, 0.0, 0.0), aim=(0.0, 0.0, -1.0), intensity_cd=1000.0)
    base.update(kw)
    return Lamp(**base)


def floor_targets(h: float, radii) -> tuple[Target, ...]:
    """Horizontal targets (normal up) at depth h below the lamp, at distance r along world +x."""
    return tuple(Target(name=f"t{i}", position=(r, 0.0, -h), normal=(0.0, 0.0, 1.0))
                 for i, r in enumerate(radii))


def lux(lamps, targets, ambient=0.0) -> np.ndarray:
    return predict(Scene(lamps=tuple(lamps), targets=tuple(targets), ambient_lux=ambient)).lux


def test_isotropic_point_source_on_a_plane():
    # E_h = I h / (h² + r²)^(3/2)
    h, radii = 2.0, [0.0, 1.0, 3.0, 10.0]
    got = lux([down_lamp(concentration=0.0, intensity_cd=500.0)], floor_targets(h, radii))
    want = [500.0 * h / (h * h + r * r) ** 1.5 for r in radii]
    np.testing.assert_allclose(got, want, rtol=REL)
    assert got[0] == pytest.approx(125.0)  # 500 cd at 2 m straight below: 500/4


@pytest.mark.parametrize("c", [1.0, 5.0, 37.5])
def test_warn_lamp_aimed_down(c):
    # E(r) = I0 h^(c+1) / (h² + r²)^((c+3)/2)
    h, radii = 3.0, [0.0, 0.5, 1.5, 4.0]
    got = lux([down_lamp(concentration=c)], floor_targets(h, radii))
    want = [1000.0 * h ** (c + 1) / (h * h + r * r) ** ((c + 3) / 2) for r in radii]
    np.testing.assert_allclose(got, want, rtol=1e-11)


def test_warn_lamp_emits_nothing_behind_it_but_a_bare_bulb_does():
    behind = (Target(name="up", position=(0.0, 0.0, 2.0), normal=(0.0, 0.0, -1.0)),)
    assert lux([down_lamp(concentration=1.0)], behind)[0] == 0.0
    assert lux([down_lamp(concentration=0.0)], behind)[0] == pytest.approx(1000.0 / 4.0)


def test_beam_angle_gives_half_intensity_at_half_beam():
    from twin.lamp import concentration_for_beam

    beam = math.radians(40.0)
    c = concentration_for_beam(beam)
    assert math.cos(beam / 2) ** c == pytest.approx(0.5, rel=1e-12)
    # normal incidence at d = 1 along the 20° direction: E = I0 * 0.5
    g = beam / 2
    t = Target(name="t", position=(math.sin(g), 0.0, -math.cos(g)),
               normal=(-math.sin(g), 0.0, math.cos(g)))
    assert lux([down_lamp(concentration=c)], [t])[0] == pytest.approx(500.0, rel=1e-12)


def test_hard_cone_cuts_at_the_half_angle():
    h, delta = 2.0, math.radians(30.0)
    edge = h * math.tan(delta)
    radii = [0.0, edge * 0.99, edge * 1.01]
    got = lux([down_lamp(concentration=0.0, cone=delta)], floor_targets(h, radii))
    assert got[0] == pytest.approx(1000.0 / 4.0)
    assert got[1] == pytest.approx(1000.0 * h / (h * h + radii[1] ** 2) ** 1.5)
    assert got[2] == 0.0


def test_soft_cone_is_half_way_at_the_middle_of_its_edge():
    # smoothstep is 1/2 at γ = δ − w/2, 1 at δ − w, 0 at δ
    h, delta, w = 1.0, math.radians(20.0), math.radians(4.0)
    angles = [delta - w - 1e-3, delta - w / 2, delta + 1e-6]
    radii = [h * math.tan(a) for a in angles]
    got = lux([down_lamp(concentration=0.0, cone=delta, cone_soft=w)], floor_targets(h, radii))
    bare = [1000.0 * h / (h * h + r * r) ** 1.5 for r in radii]
    np.testing.assert_allclose(got[:2] / np.array(bare[:2]), [1.0, 0.5], rtol=1e-9)
    assert got[2] == 0.0


def test_lamp_frame_and_flaps():
    # aim −z with default up +z (parallel) → lamp +y = world +y, +x = y × z = world −x.
    lamp = down_lamp(concentration=0.0, flaps=Flaps(x_max=0.5, y_min=-0.2))
    pts = [(-0.4, 0.0), (-0.6, 0.0), (0.6, 0.0), (0.0, -0.1), (0.0, -0.3)]
    targets = [Target(name=f"t{i}", position=(x, y, -1.0)) for i, (x, y) in enumerate(pts)]
    got = lux([lamp], targets)
    lit = got > 0
    # world x −0.4 → lamp x 0.4 (lit); −0.6 → 0.6 > x_max; +0.6 → −0.6; y −0.3 < y_min
    assert list(lit) == [True, False, True, True, False]


def test_flap_on_z_limits_depth():
    lamp = down_lamp(concentration=0.0, flaps=Flaps(z_min=1.0, z_max=2.0))
    got = lux([lamp], floor_targets(0.5, [0.0]) + floor_targets(1.5, [0.0])
              + floor_targets(2.5, [0.0]))
    assert list(got > 0) == [False, True, False]
    assert got[1] == pytest.approx(1000.0 / 1.5 ** 2)


def test_barn_doors_are_angular_limits():
    # lamp aimed +x, up +z: lamp y = world +z, x = y × z = z × x = world +y.
    h = 2.0
    lamp = Lamp(name="L", position=(0.0, 0.0, 0.0), aim=(1.0, 0.0, 0.0), intensity_cd=1000.0,
                concentration=0.0, doors=Doors(x_max=math.radians(30.0),
                                               y_min=math.radians(-10.0)))
    wall = [(h, h * math.tan(math.radians(a)), h * math.tan(math.radians(b)))
            for a, b in [(29.0, 0.0), (31.0, 0.0), (-60.0, 0.0), (0.0, -9.0), (0.0, -11.0)]]
    targets = [Target(name=f"w{i}", position=p, normal=(-1.0, 0.0, 0.0))
               for i, p in enumerate(wall)]
    got = lux([lamp], targets)
    assert list(got > 0) == [True, False, True, True, False]
    p = np.array(wall[0])
    d = np.linalg.norm(p)
    assert got[0] == pytest.approx(1000.0 * (h / d) / d ** 2)


def test_soft_doors_half_way():
    lamp = down_lamp(concentration=0.0, doors=Doors(y_max=math.radians(20.0),
                                                    soft=math.radians(10.0)))
    y = math.tan(math.radians(15.0))  # atan(y/z) = 15° = y_max − w/2
    t = Target(name="t", position=(0.0, y, -1.0))
    bare = 1000.0 / (1 + y * y) ** 1.5
    assert lux([lamp], [t])[0] == pytest.approx(0.5 * bare, rel=1e-9)


def test_hearn_baker_attenuation():
    # f(d) = min(1, 1/(a0 + a1 d + a2 d²)) replaces 1/d²
    a = (0.5, 0.1, 0.05)
    radii = [0.0, 4.0]
    got = lux([down_lamp(concentration=0.0, attenuation=a)], floor_targets(2.0, radii))
    d0 = 2.0
    f0 = min(1.0, 1.0 / (a[0] + a[1] * d0 + a[2] * d0 ** 2))
    d1 = math.hypot(2.0, 4.0)
    f1 = 1.0 / (a[0] + a[1] * d1 + a[2] * d1 ** 2)
    assert got[0] == pytest.approx(1000.0 * f0)
    assert f0 == 1.0  # clamped: 0.5 + 0.2 + 0.2 < 1
    assert got[1] == pytest.approx(1000.0 * (2.0 / d1) * f1)


@pytest.mark.parametrize("curve,level,out", [
    (DimmerCurve("linear"), 0.3, 0.3),
    (DimmerCurve("square"), 0.5, 0.25),
    (DimmerCurve("table", (0.0, 0.5, 1.0), (0.0, 0.2, 1.0)), 0.5, 0.2),
])
def test_dimmer_curves_scale_output(curve, level, out):
    got = lux([down_lamp(concentration=0.0, dimmer=curve, level=level)], floor_targets(1.0, [0]))
    assert got[0] == pytest.approx(1000.0 * out)


def test_dimmer_table_is_monotone_and_inverts():
    c = DimmerCurve("table", (0.0, 0.2, 0.4, 1.0), (0.0, 0.0, 0.5, 1.0))
    lv = np.linspace(0, 1, 1001)
    o = c.output(lv)
    assert np.all(np.diff(o) >= 0) and o[0] == 0 and o[-1] == 1
    assert float(c.level_for(0.5)) == pytest.approx(0.4, abs=1e-9)
    assert float(c.level_for(0.0)) == 0.0  # plateau maps to its lowest level
    assert float(DimmerCurve("square").level_for(0.25)) == pytest.approx(0.5)


def test_colour_is_a_tint_with_luminous_intensity_kept():
    red = down_lamp(concentration=0.0, color=(1.0, 0.0, 0.0))
    p = predict(Scene(lamps=(red,), targets=floor_targets(1.0, [0.0])))
    assert p.lux[0] == pytest.approx(1000.0)
    np.testing.assert_allclose(p.rgb[0], [1000.0 / 0.2126, 0.0, 0.0])


def test_superposed_lamps_and_ambient():
    a = down_lamp(name="a", concentration=0.0)
    b = down_lamp(name="b", concentration=0.0, position=(0.0, 0.0, -1.0), intensity_cd=50.0)
    got = lux([a, b], floor_targets(2.0, [0.0]), ambient=12.5)
    assert got[0] == pytest.approx(1000.0 / 4 + 50.0 / 1 + 12.5)


def test_disc_lamp_on_axis_is_exact_and_bounded():
    # Lambertian disc (c = 1), radius r: E = I0 / (r² + h²) on the axis, finite as h → 0
    r = 0.2
    hs = [2.0, 0.5, 1e-3, 1e-9]
    got = lux([down_lamp(concentration=1.0, radius_m=r)], [floor_targets(h, [0.0])[0] for h in hs])
    np.testing.assert_allclose(got, [1000.0 / (r * r + h * h) for h in hs], rtol=1e-12)
    assert got.max() <= 1000.0 / r ** 2


def test_grazing_incidence_goes_smoothly_to_zero():
    # target normal tilted from the lamp direction by 90° ± ε: cos θ = ±sin ε
    for eps in (1e-3, 1e-9, 0.0, -1e-9, -1e-3):
        t = Target(name="t", position=(0.0, 0.0, -1.0), normal=(1.0, 0.0, math.sin(eps)))
        e = lux([down_lamp(concentration=0.0)], [t])[0]
        assert e >= 0.0
        assert e == pytest.approx(1000.0 * max(math.sin(eps), 0.0) /
                                  math.hypot(1.0, math.sin(eps)), abs=1e-9)


@pytest.mark.parametrize("c,cut_deg,want", [
    (0.0, 180.0, 4 * math.pi),  # a bare bulb: 4π I0
    (1.0, 90.0, math.pi),  # cos law over the hemisphere: π I0
    (3.0, 30.0, 2 * math.pi * (1 - math.cos(math.radians(30)) ** 4) / 4),
])
def test_warn_flux_closed_form(c, cut_deg, want):
    from twin.lamp import warn_flux

    assert warn_flux(1.0, c, math.radians(cut_deg)) == pytest.approx(want, rel=1e-12)
    # energy closure by quadrature: Φ = ∫ I0 cos^c γ · 2π sin γ dγ over [0, cut]
    g = np.linspace(0.0, math.radians(cut_deg), 200001)
    f = np.cos(g) ** c * 2 * math.pi * np.sin(g)
    assert np.sum((f[1:] + f[:-1]) / 2 * np.diff(g)) == pytest.approx(want, rel=1e-8)
