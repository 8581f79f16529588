"""Meshes, primitives, transforms and materials against hand-computed numbers."""

import math

import numpy as np
import pytest

from twin import geometry as g
from twin.tolerances import EXACT_REL


def test_box_area_volume_and_outward_normals():
    m = g.box((1.0, 2.0, 3.0))
    assert m.n_faces == 12
    assert m.face_areas.sum() == pytest.approx(2 * (1 * 2 + 2 * 3 + 3 * 1), rel=EXACT_REL)
    centroids = m.triangles.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", centroids, m.face_normals) > 0)


def test_quad_and_disc():
    q = g.quad((2.0, 3.0))
    assert q.face_areas.sum() == pytest.approx(6.0, rel=EXACT_REL)
    assert np.allclose(q.face_normals, [0, 0, 1])
    n, r = 12, 0.5
    d = g.disc(r, sections=n)
    # a regular n-gon inscribed in radius r: (n/2) r² sin(2π/n)
    assert d.face_areas.sum() == pytest.approx(0.5 * n * r * r * math.sin(2 * math.pi / n),
                                               rel=EXACT_REL)
    assert np.allclose(d.face_normals, [0, 0, 1])


def test_sphere_and_cylinder_sizes():
    s = g.sphere(2.0, subdivisions=2)
    assert np.allclose(np.linalg.norm(s.vertices, axis=1), 2.0)
    assert s.n_faces == 20 * 4 ** 2
    c = g.cylinder(0.5, 2.0, sections=16)
    assert np.allclose(c.bounds, [[-0.5, -0.5, -1.0], [0.5, 0.5, 1.0]])


def test_transform_order_scale_rotate_translate():
    m = g.transformed(g.quad((2.0, 2.0)),
                      g.transform_matrix((10.0, 0.0, 0.0), (0.0, 0.0, 90.0), 2.0))
    # (1, 1, 0) → scale 2 → (2, 2) → rotate 90° about z → (−2, 2) → translate → (8, 2)
    assert np.allclose(m.vertices[2], [8.0, 2.0, 0.0])
    assert m.face_areas.sum() == pytest.approx(16.0, rel=EXACT_REL)


def test_mirror_keeps_normals_outward():
    m = g.transformed(g.box((1.0, 1.0, 1.0)), g.transform_matrix(scale=(-1.0, 1.0, 1.0)))
    centroids = m.triangles.mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", centroids, m.face_normals) > 0)


def test_combine_keeps_parts_and_materials():
    a = g.box((1, 1, 1), g.SurfaceMaterial(reflectance=(0.1, 0.2, 0.3)), name="a")
    b = g.quad((1, 1), g.SurfaceMaterial(transmittance=(0.0, 0.0, 0.8),
                                         reflectance=(0.0, 0.0, 0.1)), name="b")
    m = g.combine([a, b])
    assert m.parts == ("a", "b")
    assert np.allclose(m.face_reflectance[:12], [0.1, 0.2, 0.3])
    assert np.allclose(m.face_transmittance[12:], [0.0, 0.0, 0.8])
    assert m.transmissive_faces.sum() == 2
    assert m.vertices.dtype == np.float64 and not m.vertices.flags.writeable


@pytest.mark.parametrize("kw", [dict(reflectance=(1.2, 0.5, 0.5)),
                                dict(transmittance=(-0.1, 0, 0)),
                                dict(reflectance=(0.6, 0.6, 0.6), transmittance=(0.5, 0, 0)),
                                dict(refractive_index=0.0)])
def test_material_refuses_unphysical(kw):
    with pytest.raises(ValueError):
        g.SurfaceMaterial(**kw)


def test_clean_arrays_drops_and_counts():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 1], [2, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 1], [0, 1, 4], [0, 1, 9]])
    vv, ff, rep = g.clean_arrays(v, f)
    assert ff.tolist() == [[0, 1, 2]]
    # one NaN face; (0,1,1) repeats a corner and (0,1,4) is collinear: 2 degenerate
    assert (rep.nonfinite, rep.degenerate, rep.bad_index) == (1, 2, 1)
