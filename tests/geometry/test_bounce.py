"""Bounce light against the integrating sphere: E = E_d/(1 − ρ), truncated E_d Σ ρ^j."""

import numpy as np
import pytest

from twin import geometry as g
from twin.fidelity import predict_at_fidelity
from twin.scene import Lamp, Scene, Target

R, I0 = 2.0, 1000.0


def sphere_scene(rho, two_sided=True, n_targets=6):
    m = g.sphere(R, 3, g.SurfaceMaterial(reflectance=(rho,) * 3, two_sided=two_sided))
    c = m.triangles.mean(axis=1)[:: len(m.faces) // n_targets][:n_targets]
    inward = -c / np.linalg.norm(c, axis=1, keepdims=True)
    lamp = Lamp("bulb", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), I0, concentration=0.0)
    sc = Scene((lamp,), tuple(Target(f"w{i}", tuple(p), tuple(n))
                              for i, (p, n) in enumerate(zip(c, inward, strict=True))))
    e_d = I0 / np.einsum("ij,ij->i", c, c)  # on the wall, normal incidence
    return sc, m, e_d


@pytest.mark.parametrize("rho", [0.5, 0.8])
def test_integrating_sphere_converged(rho):
    sc, m, e_d = sphere_scene(rho)
    p = predict_at_fidelity(sc, m, "bounce", bounces=None, samples=64, tolerance=None)
    # faceting (1280 faces) and the tail cut leave well under 2 %
    assert p.lux == pytest.approx(e_d / (1.0 - rho), rel=0.02)
    assert np.all(p.lux_err < 0.01 * p.lux)


@pytest.mark.parametrize("k", [1, 2, 4])
def test_integrating_sphere_truncated(k):
    rho = 0.6
    sc, m, e_d = sphere_scene(rho)
    p = predict_at_fidelity(sc, m, "bounce", bounces=k, samples=64)
    exact = e_d * sum(rho ** j for j in range(k + 1))
    assert p.lux == pytest.approx(exact, rel=0.01)


def test_one_sided_sphere_is_black_inside():
    """Icosphere normals point out; one-sided, the inside is its black back: no bounce."""
    sc, m, e_d = sphere_scene(0.9, two_sided=False)
    p = predict_at_fidelity(sc, m, "bounce", bounces=3, samples=16)
    assert p.lux == pytest.approx(e_d, rel=1e-12)


def test_open_set_bounce_below_direct_and_finite():
    floor = g.quad((6.0, 6.0), g.SurfaceMaterial(reflectance=(0.8, 0.4, 0.2)))
    wall = g.transformed(g.quad((6.0, 3.0), g.SurfaceMaterial(reflectance=(0.9,) * 3)),
                         g.transform_matrix((0.0, 3.0, 1.5), (90.0, 0.0, 0.0)))
    lamp = Lamp("l", (0.0, 0.0, 2.5), (0.0, 0.0, -1.0), 1000.0, concentration=1.0)
    sc = Scene((lamp,), (Target("face", (0.0, 1.0, 1.5), (0.0, -1.0, 0.0)),
                         Target("up", (0.0, 0.0, 1.0), (0.0, 0.0, 1.0))))
    d = predict_at_fidelity(sc, g.combine([floor, wall]), "shadows")
    b = predict_at_fidelity(sc, g.combine([floor, wall]), "bounce", bounces=4, samples=64)
    assert np.all(np.isfinite(b.lux)) and np.all(b.lux > d.lux)
    # the floor's red tint shows in the bounce light on a face looking away from the lamp
    extra = b.rgb[0] - d.rgb[0]
    assert extra[0] > extra[1] > extra[2] > 0


def table_scene():
    """A receiver on a 40 m grey floor under a 2 m × 2 m opaque table top, a point lamp above."""
    grey = g.SurfaceMaterial(reflectance=(0.5,) * 3)
    floor = g.quad((40.0, 40.0), grey)
    top = g.transformed(g.box((2.0, 2.0, 0.05), grey), g.transform_matrix((0.0, 0.0, 0.75)))
    lamp = Lamp("l", (0.0, 0.0, 3.0), (0.0, 0.0, -1.0), 1000.0, concentration=0.0)
    return Scene((lamp,), (Target("under", (0.0, 0.0, 0.0)),)), g.combine([floor, top])


def test_light_under_a_table_arrives_at_the_second_bounce():
    """A receiver on the floor under a 2 m × 2 m opaque table top, a point lamp above it: the
    receiver is in the umbra and sees only the top's unlit underside (the floor is in its own
    plane, past the edge is open sky), so one bounce gives exactly 0; floor → underside brings
    light at the second. The automatic bounce count must not stop after the first (a stop
    rule on the last bounce's share did)."""
    sc, mesh = table_scene()
    one = predict_at_fidelity(sc, mesh, "bounce", bounces=1, bounce_samples=256)
    auto = predict_at_fidelity(sc, mesh, "bounce", bounces=None, bounce_samples=256)
    many = predict_at_fidelity(sc, mesh, "bounce", bounces=12, bounce_samples=256, seed=5)
    assert one.lux[0] == 0.0
    assert auto.choices["bounces"] >= 2 and auto.lux[0] > 4 * auto.lux_err[0] > 0
    assert abs(auto.lux[0] - many.lux[0]) <= 4 * np.hypot(auto.lux_err[0], many.lux_err[0]) \
        + 0.02 * many.lux[0]


def test_one_bounce_under_a_table_shows_what_it_leaves_out():
    """--bounces 1 under the table gathers 0 lx: its light starts at the second bounce. The
    error bar must still hold the rest (the bound comes from one more bounce, traced for it),
    not claim 0 from the first bounce's 0."""
    sc, mesh = table_scene()
    one = predict_at_fidelity(sc, mesh, "bounce", bounces=1, bounce_samples=256)
    many = predict_at_fidelity(sc, mesh, "bounce", bounces=12, bounce_samples=1024, seed=5)
    assert one.lux[0] == 0.0 and many.lux[0] > 0
    assert one.lux_err_truncation[0] >= many.lux[0] - 3.0 * many.lux_err[0]
    assert abs(many.lux[0] - one.lux[0]) <= 3.0 * one.lux_err[0]
