"""Hard shadows, gels and scale invariance against hand-derived values."""

import numpy as np
import pytest

# every test here on the compiled shadow-ray builder and on the numpy reference
from tests.geometry.test_native_rays import ray_builder  # noqa: F401
from twin import geometry as g
from twin.direct import LUMA
from twin.fidelity import predict_at_fidelity
from twin.scene import Lamp, Scene, Target
from twin.shadows import segment_hits_boxes
from twin.tolerances import EXACT_REL

H, I0 = 3.0, 900.0


def bulb(scale=1.0, **kw):
    return Lamp("bulb", (0.0, 0.0, H * scale), (0.0, 0.0, -1.0), I0 * scale ** 2,
                concentration=0.0, **kw)


def e_plane(r, h=H, i0=I0):
    """Point source on a plane: E = I h / (h² + r²)^(3/2)."""
    return i0 * h / (h * h + r * r) ** 1.5


def test_umbra_of_opaque_disc_and_its_neighbour(caster_kind):
    # occluder radius b = 0.5 at z = 1.5 under a point lamp at H = 3: umbra radius
    # bH/(H − z) = 1.0 on the floor; targets ≥ 1 cm from that edge
    occ = g.transformed(g.disc(0.5, 64), g.transform_matrix((0.0, 0.0, 1.5)))
    radii = [0.0, 0.5, 0.98, 1.02, 1.5]
    sc = Scene((bulb(),), tuple(Target(f"r{r}", (r, 0.0, 0.0)) for r in radii))
    p = predict_at_fidelity(sc, occ, "shadows", caster=caster_kind)
    assert p.lux[:3].tolist() == [0.0, 0.0, 0.0]
    assert p.lux[3:] == pytest.approx([e_plane(1.02), e_plane(1.5)], rel=EXACT_REL)
    assert np.all(p.lux_err == 0)


def test_blue_gel_passes_only_80_percent_blue(caster_kind):
    gel = g.transformed(g.quad((1.0, 1.0), g.SurfaceMaterial(reflectance=(0, 0, 0.1),
                                                             transmittance=(0.0, 0.0, 0.8))),
                        g.transform_matrix((0.0, 0.0, 2.0)))
    sc = Scene((bulb(),), (Target("under", (0.0, 0.0, 0.0)), Target("beside", (2.0, 0, 0))))
    e0, e2 = e_plane(0.0), e_plane(2.0)
    for level in ("shadows", "soft"):
        p = predict_at_fidelity(sc, gel, level, caster=caster_kind)
        assert p.rgb[0] == pytest.approx([0.0, 0.0, 0.8 * e0], rel=EXACT_REL, abs=1e-12)
        assert p.lux[0] == pytest.approx(0.8 * LUMA[2] * e0, rel=EXACT_REL)
        assert p.rgb[1] == pytest.approx([e2, e2, e2], rel=EXACT_REL)


def test_gels_multiply_and_opaque_wins(caster_kind):
    mat = g.SurfaceMaterial(reflectance=(0, 0, 0), transmittance=(0.5, 0.8, 0.9))
    sheets = [g.transformed(g.quad((1, 1), mat), g.transform_matrix((0, 0, z)))
              for z in (1.0, 2.0)]
    sc = Scene((bulb(),), (Target("t", (0.0, 0.0, 0.0)),))
    p = predict_at_fidelity(sc, g.combine(sheets), "shadows", caster=caster_kind)
    assert p.rgb[0] == pytest.approx(np.array([0.25, 0.64, 0.81]) * e_plane(0.0), rel=EXACT_REL)
    flag = g.transformed(g.quad((1, 1)), g.transform_matrix((0, 0, 1.5)))
    p = predict_at_fidelity(sc, g.combine(sheets + [flag]), "shadows", caster=caster_kind)
    assert p.lux[0] == 0.0


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_same_set_in_mm_m_km_gives_same_lux(scale, caster_kind):
    """All lengths × s and intensities × s²: lux unchanged; a target lying on the floor
    gets no self-shadow (acne) and the flag's shadow is where it was."""
    floor = g.transformed(g.quad((10.0, 10.0)), g.transform_matrix(scale=scale))
    flag = g.transformed(g.quad((1.0, 1.0)), g.transform_matrix((0, 0, 1.5 * scale),
                                                                scale=scale))
    xs = [0.0, 0.4, 1.2, 2.0]
    sc = Scene((bulb(scale),), tuple(Target(f"x{x}", (x * scale, 0.0, 0.0)) for x in xs))
    p = predict_at_fidelity(sc, g.combine([floor, flag]), "shadows", caster=caster_kind)
    # the flag (half-size 0.5 at half height) shadows |x| < 1.0 on the floor
    assert p.lux[:2].tolist() == [0.0, 0.0]
    assert p.lux[2:] == pytest.approx([e_plane(1.2), e_plane(2.0)], rel=1e-9)


def test_segment_box_test():
    boxes = np.array([[[-1, -1, 1], [1, 1, 2]]], float)
    a = np.array([[0, 0, 0], [5, 0, 0], [0, 0, 0], [0, 0, 3]], float)
    b = np.array([[0, 0, 3], [5, 0, 3], [0, 0, 0.99], [3, 0, 3]], float)
    assert segment_hits_boxes(a, b, boxes).tolist() == [True, False, False, False]
    assert segment_hits_boxes(a[2:3], b[2:3], boxes, pad=0.02).tolist() == [True]


def test_two_lamps_each_shadow_its_own_side(caster_kind):
    """Point lamps at x = ±1, h = 3, over an opaque disc b = 0.5 at z = 1.5 on the axis: each
    lamp's umbra on the floor is a disc of radius 1 centred at x = ∓1. A target at x = −1.5
    sees only the lamp at −1, one at x = +1.5 only the lamp at +1, one at y = 1.5 both."""
    occ = g.transformed(g.disc(0.5, 64), g.transform_matrix((0.0, 0.0, 1.5)))
    lamps = tuple(Lamp(n, (x, 0.0, H), (0.0, 0.0, -1.0), I0, concentration=0.0)
                  for n, x in (("plus", 1.0), ("minus", -1.0)))
    pts = [(-1.5, 0.0, 0.0), (1.5, 0.0, 0.0), (0.0, 1.5, 0.0)]
    sc = Scene(lamps, tuple(Target(f"p{i}", p) for i, p in enumerate(pts)))
    p = predict_at_fidelity(sc, occ, "shadows", caster=caster_kind)
    near, both = e_plane(0.5), e_plane(np.hypot(1.0, 1.5))
    assert p.per_lamp[0] == pytest.approx([0.0, near], rel=EXACT_REL)
    assert p.per_lamp[1] == pytest.approx([near, 0.0], rel=EXACT_REL)
    assert p.per_lamp[2] == pytest.approx([both, both], rel=EXACT_REL)
