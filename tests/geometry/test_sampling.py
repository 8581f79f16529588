"""Disc samples and soft shadows: exact halves, uniformity, 4σ tests with fixed seeds."""

import numpy as np
import pytest

from twin import geometry as g
from twin.fidelity import predict_at_fidelity
from twin.sampling import disc_samples, soft_transmission
from twin.scene import Lamp, Scene, Target
from twin.shadows import prepare
from twin.tolerances import SIGMAS
from twin.vec import lamp_frame


@pytest.mark.parametrize("method", ["sobol", "stratified", "random"])
def test_disc_samples_are_uniform(method):
    xy = disc_samples(4096, method, np.random.default_rng(3))
    r2 = np.einsum("ij,ij->i", xy, xy)
    assert r2.max() <= 1.0
    # uniform on the unit disc: E[r²] = 1/2, E[x] = E[y] = 0, a quarter in each quadrant
    assert r2.mean() == pytest.approx(0.5, abs=0.02)
    assert np.abs(xy.mean(axis=0)).max() < 0.03
    assert np.mean((xy[:, 0] > 0) & (xy[:, 1] > 0)) == pytest.approx(0.25, abs=0.02)


def half_plane(angle_deg, z=1.0):
    """An opaque half-plane at height z whose straight edge passes over the origin."""
    q = g.transformed(g.quad((20.0, 20.0)), g.transform_matrix((10.0, 0.0, 0.0)))
    return g.transformed(q, g.transform_matrix((0.0, 0.0, z), (0.0, 0.0, angle_deg)))


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_half_plane_edge_gives_half_at_soft_level(seed):
    """Under the edge of an opaque half-plane, below the centre of a disc lamp: exactly half
    the unshadowed value (the plane through the receiver and the edge bisects the disc)."""
    rng = np.random.default_rng(100 + seed)
    angle = rng.uniform(0.0, 360.0)  # edges never line up with the sampling grid
    a, h, i0 = 0.3, 2.0, 1000.0
    lamp = Lamp("soft", (0.0, 0.0, h), (0.0, 0.0, -1.0), i0, concentration=1.0, radius_m=a)
    sc = Scene((lamp,), (Target("edge", (0.0, 0.0, 0.0)),))
    unshadowed = i0 / (a * a + h * h)  # Lambertian disc on its axis
    p = predict_at_fidelity(sc, half_plane(angle), "soft", samples=256, seed=seed)
    assert p.lux_err[0] > 0
    assert p.lux_err[0] < 0.05 * unshadowed  # the test can fail
    assert abs(p.lux[0] - 0.5 * unshadowed) <= SIGMAS * p.lux_err[0]


@pytest.mark.parametrize("method", ["sobol", "stratified", "random"])
def test_soft_transmission_numpy_and_embree(method, caster_kind):
    fr = lamp_frame(np.array([0, 0, -1.0]), np.array([0, 1.0, 0]))
    occ = prepare(half_plane(37.0), caster_kind)
    m, se = soft_transmission(occ, np.zeros((1, 3)), np.array([[0, 0, 1.0]]),
                              np.array([[0, 0, 2.0]]), fr[None], np.array([0.3]), 512, 1e-5,
                              method=method, seed=9)
    assert abs(m[0, 0] - 0.5) <= SIGMAS * se[0, 0] and se[0, 0] < 0.05


def test_clear_disc_is_exactly_visible():
    fr = lamp_frame(np.array([0, 0, -1.0]), np.array([0, 1.0, 0]))
    occ = prepare(half_plane(10.0, z=5.0))  # above the lamp: never in the way
    m, se = soft_transmission(occ, np.zeros((2, 3)), np.array([[0, 0, 1.0]] * 2),
                              np.array([[0, 0, 2.0]] * 2), np.stack([fr, fr]),
                              np.array([0.3, 0.3]), 64, 1e-5)
    assert np.allclose(m, 1.0, rtol=1e-14) and np.all(se < 1e-14)


def test_penumbra_of_coaxial_disc():
    """Disc lamp a = 0.2 at H = 3, opaque disc b = 0.5 at z = 1.5: umbra radius
    (bH − az)/(H − z) = 0.8, penumbra radius (bH + az)/(H − z) = 1.2 on the floor."""
    lamp = Lamp("l", (0.0, 0.0, 3.0), (0.0, 0.0, -1.0), 1000.0, radius_m=0.2)
    occ = g.transformed(g.disc(0.5, 128), g.transform_matrix((0.0, 0.0, 1.5)))
    xs = [0.7, 0.9, 1.1, 1.3]
    sc = Scene((lamp,), tuple(Target(f"x{x}", (x, 0.0, 0.0)) for x in xs))
    direct = predict_at_fidelity(sc, None, "direct").lux
    p = predict_at_fidelity(sc, occ, "soft", samples=256)
    assert p.lux[0] == 0.0  # umbra
    assert 0 < p.lux[1] < p.lux[2] < direct[2]  # inside the penumbra, rising outward
    assert p.lux[3] == pytest.approx(direct[3], rel=1e-12)  # outside: full
