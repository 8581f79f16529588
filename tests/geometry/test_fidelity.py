"""The fidelity levels and the tolerance chooser: model only what the scene requires."""

import numpy as np
import pytest

from twin import geometry as g
from twin.fidelity import predict_at_fidelity
from twin.prediction import predict
from twin.scene import Lamp, Scene, Target


def flag_set(rho_floor=0.3):
    floor = g.quad((10.0, 10.0), g.SurfaceMaterial(reflectance=(rho_floor,) * 3), name="floor")
    flag = g.transformed(g.quad((1.0, 1.0), g.SurfaceMaterial(reflectance=(0.03,) * 3),
                                name="flag"), g.transform_matrix((0.4, 0.0, 1.5), (0, 0, 23)))
    lamps = (Lamp("key", (0.0, 0.0, 3.0), (0.0, 0.0, -1.0), 1000.0, radius_m=0.25),
             Lamp("fill", (3.0, 0.0, 3.0), (-1.0, 0.0, -1.0), 500.0))
    targets = tuple(Target(f"t{i}", (x, 0.3, 0.0)) for i, x in
                    enumerate(np.linspace(-1.6, 1.6, 9)))
    return Scene(lamps, targets), g.combine([floor, flag])


def test_direct_level_is_the_core_model():
    sc, mesh = flag_set()
    a = predict_at_fidelity(sc, mesh, "direct")
    b = predict(sc)
    assert np.array_equal(a.lux, b.lux) and np.array_equal(a.rgb, b.rgb)


def test_no_geometry_every_level_equals_direct():
    sc, _ = flag_set()
    b = predict(sc)
    for level in ("shadows", "soft", "bounce"):
        p = predict_at_fidelity(sc, None, level)
        assert np.allclose(p.lux, b.lux, rtol=1e-14)


def test_chooser_casts_no_rays_where_nothing_can_block():
    sc, _ = flag_set()
    far = g.transformed(g.box((1.0, 1.0, 1.0)), g.transform_matrix((20.0, 20.0, 0.5)))
    p = predict_at_fidelity(sc, far, "bounce", tolerance=0.01)
    assert p.choices["shadow_pairs"] == 0
    assert any("need no rays" in line for line in p.explanation)
    assert np.allclose(p.lux, predict(sc).lux, rtol=1e-14)
    # the targets' own (black) floor is not "between" them and the lamps either
    floor = g.quad((10.0, 10.0), g.SurfaceMaterial(reflectance=(0.0,) * 3))
    p = predict_at_fidelity(sc, g.combine([floor, far]), "bounce", tolerance=0.01)
    assert p.choices["shadow_pairs"] == 0
    assert np.allclose(p.lux, predict(sc).lux, rtol=1e-14)
    # a flag over them is
    sc2, mesh = flag_set()
    p = predict_at_fidelity(sc2, mesh, "shadows", tolerance=0.01)
    assert 0 < p.choices["shadow_pairs"] < 2 * len(sc2.targets)


def test_chooser_skips_bounce_for_a_dark_set():
    sc, mesh = flag_set(rho_floor=0.0)
    p = predict_at_fidelity(sc, mesh, "bounce", tolerance=0.02)
    assert "bounces" not in p.choices
    assert any(line.startswith("bounce: skipped") for line in p.explanation)


def test_chooser_meets_its_tolerance_against_a_converged_reference():
    sc, mesh = flag_set()
    tol = 0.02
    ref = predict_at_fidelity(sc, mesh, "bounce", samples=4096, bounces=None,
                              bounce_samples=4096, seed=99)
    p = predict_at_fidelity(sc, mesh, "bounce", tolerance=tol, seed=1)
    bound = tol * ref.lux + 4 * np.hypot(ref.lux_err, p.lux_err)
    assert np.all(np.abs(p.lux - ref.lux) <= bound)
    assert p.explanation[-1].startswith("chosen:")


def test_bad_arguments():
    sc, mesh = flag_set()
    with pytest.raises(ValueError):
        predict_at_fidelity(sc, mesh, "photon-map")
    with pytest.raises(ValueError):
        predict_at_fidelity(sc, mesh, "soft", samples=0)
    with pytest.raises(ValueError):
        predict_at_fidelity(sc, mesh, "soft", tolerance=1.5)
