"""The renderer's compiled passes (twin/_native/shade.c) against hand-derived images and
against the numpy path (the reference), on both paths where the expected values come from
geometry: a Lambertian floor under a point lamp (closed form per pixel), a one-sided face
seen from behind, Blinn and Phong highlights of a flat mirror-like floor at the lamp's
mirror image, subpixel averaging, and the progress callback."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import twin.render
import twin.render.camera
import twin.render.native_path
from tests.render.pinhole import hit_plane, pixel_dirs, project
from twin import geometry as geo
from twin.direct import luminance
from twin.render import RenderOptions, render
from twin.render.camera import Camera
from twin.scene import Lamp, Scene

NATIVE = twin.render.native_path._C
needs_c = pytest.mark.skipif(NATIVE is None, reason="twin._native.shade not built")


@pytest.fixture(params=["c", "numpy"])
def path(request, monkeypatch):
    """Run a test on the compiled path and on the numpy path."""
    if request.param == "c":
        if NATIVE is None:
            pytest.skip("twin._native.shade not built")
    else:
        monkeypatch.setattr(twin.render.native_path, "_C", None)
        monkeypatch.setattr(twin.render.camera, "_C", None)
    return request.param


def cam(pos, at, fov_deg, w, h, up=(0.0, 0.0, 1.0)) -> Camera:
    return Camera("t", tuple(pos), tuple(at), up, math.radians(fov_deg), w, h, 1.0)


def floor(material, size=400.0) -> geo.Mesh:
    return geo.quad((size, size), material, "floor")


def test_the_compiled_path_is_taken_when_built():
    """Under LAMPRIG_NATIVE=require (scripts/test) the module must be there, and a render on
    Embree must use it (else the comparisons below would compare numpy with itself)."""
    if os.environ.get("LAMPRIG_NATIVE", "auto") == "require":
        assert NATIVE is not None
    if NATIVE is None:
        pytest.skip("twin._native.shade not built")
    lamp = Lamp("bulb", (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), 100.0, concentration=0.0)
    res = render(Scene((lamp,), ()), floor(geo.SurfaceMaterial()),
                 cam((0, -3, 1), (0, 0, 0), 40, 8, 6), RenderOptions())
    assert res.path == "c"


def test_lambert_floor_every_pixel_is_the_closed_form(path):
    """A bare bulb (c = 0) at height h over a floor of ρ = (0.2, 0.5, 0.8), ambient 10 lx:
    each pixel is L = ρ (E_a + I h/(h² + r²)^(3/2)) / π with the ray's hit found by hand."""
    w, h, fov = 64, 48, 60.0
    rho = np.array([0.2, 0.5, 0.8])
    lamp = Lamp("bulb", (0.3, 0.5, 2.0), (0.0, 0.0, -1.0), 800.0, concentration=0.0)
    cpos, cat = (-1.0, -3.0, 2.5), (0.3, 0.0, 0.0)
    res = render(Scene((lamp,), (), ambient_lux=10.0), floor(geo.SurfaceMaterial(tuple(rho))),
                 cam(cpos, cat, fov, w, h), RenderOptions(level="shadows"))
    x, t = hit_plane(cpos, pixel_dirs(cpos, cat, fov, w, h), (0, 0, 0), (0, 0, 1))
    r2 = (x[..., 0] - 0.3) ** 2 + (x[..., 1] - 0.5) ** 2
    e = 800.0 * 2.0 / (4.0 + r2) ** 1.5 + 10.0
    want = rho * e[..., None] / math.pi
    assert np.all(t > 0)
    # hit points come from Embree in float32: relative 1e-5 covers their effect on E
    np.testing.assert_allclose(res.luminance, want, rtol=1e-5)
    np.testing.assert_allclose(res.depth, t, rtol=1e-5)
    assert res.rays["shadow"] == w * h  # one shadow ray per lit pixel–lamp pair


def test_one_sided_face_seen_from_behind_is_black(path):
    """A one-sided floor seen from below reflects nothing, not even ambient light; the same
    floor seen from above is lit."""
    mat = geo.SurfaceMaterial((0.5, 0.5, 0.5), two_sided=False)
    lamp = Lamp("bulb", (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), 400.0, concentration=0.0)
    scene = Scene((lamp,), (), ambient_lux=5.0)
    below = render(scene, floor(mat, 4.0), cam((0, -1, -2), (0, 0, 0), 40, 16, 12))
    above = render(scene, floor(mat, 4.0), cam((0, -1, 2), (0, 0, 0), 40, 16, 12))
    assert np.all(np.isfinite(below.depth)) and np.all(below.luminance == 0.0)
    assert np.all(above.luminance > 0.0)


@pytest.mark.parametrize("model", ["blinn", "phong"])
def test_flat_highlight_at_the_lamps_mirror_image(path, model):
    """A black shiny floor (ρ = 0, k_s = 1, n_s = 2000): N·H = 1 and V·R = 1 both hold where
    the line from the eye to the lamp's mirror image (below the floor) meets it; the
    brightest pixel is that point's image and its value is k_s E⊥/π, E⊥ = I/d²."""
    w = h = 121
    fov = 40.0
    mat = geo.SurfaceMaterial((0.0, 0.0, 0.0), k_s=1.0, n_s=2000.0)
    lp = np.array([0.7, 1.5, 2.0])
    lamp = Lamp("bulb", tuple(lp), (0.0, 0.0, -1.0), 300.0, concentration=0.0)
    cpos = np.array([-0.5, -2.0, 1.2])
    img = lp * np.array([1.0, 1.0, -1.0])
    s = cpos[2] / (cpos[2] - img[2])
    p = cpos + s * (img - cpos)  # on z = 0
    cat = p
    res = render(Scene((lamp,), ()), floor(mat), cam(cpos, cat, fov, w, h),
                 RenderOptions(level="shadows", specular=model))
    lum = res.luminance[..., 1]
    j, i = project(cpos, cat, fov, w, h, p)
    ii, jj = np.unravel_index(np.argmax(lum), lum.shape)
    assert math.hypot(jj - j, ii - i) <= 1.0
    e_perp = 300.0 / np.sum((lp - p) ** 2)
    assert lum.max() == pytest.approx(e_perp / math.pi, rel=0.02)
    assert np.all(res.luminance >= 0.0)


def test_subpixels_average_the_closed_form_and_progress_counts_every_ray(path):
    """subpixels = 2: each pixel is the mean of the closed form at the 2 × 2 subpixel rays
    (a camera of 2W × 2H); progress reports reach (total, total) without going back."""
    w, h, fov = 20, 14, 50.0
    lamp = Lamp("bulb", (0.0, 0.0, 1.5), (0.0, 0.0, -1.0), 500.0, concentration=0.0)
    cpos, cat = (0.5, -2.5, 1.0), (0.0, 0.0, 0.0)
    seen = []
    res = render(Scene((lamp,), ()), floor(geo.SurfaceMaterial((0.6, 0.6, 0.6))),
                 cam(cpos, cat, fov, w, h), RenderOptions(subpixels=2),
                 progress=lambda d, t: seen.append((d, t)))
    x, _ = hit_plane(cpos, pixel_dirs(cpos, cat, fov, 2 * w, 2 * h), (0, 0, 0), (0, 0, 1))
    e = 500.0 * 1.5 / (1.5**2 + x[..., 0] ** 2 + x[..., 1] ** 2) ** 1.5
    want = (0.6 * e / math.pi).reshape(h, 2, w, 2).mean(axis=(1, 3))
    np.testing.assert_allclose(res.luminance[..., 0], want, rtol=1e-5)
    assert seen and seen[-1] == (4 * w * h, 4 * w * h)
    assert all(b[0] >= a[0] for a, b in zip(seen, seen[1:], strict=False))


@needs_c
@pytest.mark.parametrize("level", ["direct", "shadows"])
def test_compiled_path_matches_numpy_on_the_studio_set(monkeypatch, level):
    """configs/studio-set.toml (gel, glass sphere, flag, smooth head, doors, soft cone) at
    640 × 360 on both paths: same ray counts, same depth, same luminance.

    Tolerance: both paths evaluate the same float64 formulas and build bit-identical
    float32 shadow rays (so Embree answers the same), differing in summation order (a matrix
    product vs a running sum per pixel) and a few divisions done as products with the
    reciprocal (x/π vs x·(1/π), N·L/d): ~1e-15 relative, measured
    ≤ 3e-12 cd/m² on a maximum of 110 cd/m². Allowed: 1e-9 relative (+1e-12 cd/m²) on
    every pixel but 0.05 % of them — a float32 ray of a shadow edge rounded differently
    by a future change of either ray builder flips a pixel without either path being
    wrong — and the image's mean luminance within 1e-6 relative."""
    from rig.config import load_config

    cfg = load_config(os.path.join(os.path.dirname(__file__), "..", "..", "configs",
                                   "studio-set.toml"))
    mesh = cfg.geometry.mesh
    camera = cfg.cameras["main"]
    opt = RenderOptions(level=level)
    c = render(cfg.scene, mesh, camera, opt)
    monkeypatch.setattr(twin.render.native_path, "_C", None)
    ref = render(cfg.scene, mesh, camera, opt)
    assert (c.path, ref.path) == ("c", "numpy")  # two paths were compared
    assert c.rays == ref.rays
    np.testing.assert_array_equal(c.depth, ref.depth)
    lc, lr = luminance(c.luminance), luminance(ref.luminance)
    assert np.all(np.isfinite(lc)) and lc.min() >= 0.0
    close = np.abs(lc - lr) <= 1e-9 * np.abs(lr) + 1e-12
    assert np.count_nonzero(~close) <= 5e-4 * lc.size
    assert lc.mean() == pytest.approx(lr.mean(), rel=1e-6)
    assert lr.max() > 50.0  # the set is lit (the comparison is not of two black images)


@needs_c
def test_kernels_refuse_short_buffers():
    """A wrong size from the Python side raises ValueError instead of reading past an
    array."""
    d64 = np.empty((9, 3))
    e32 = np.empty((10, 3), np.float32)
    with pytest.raises(ValueError, match="d64"):
        NATIVE.camera_rays(0, 10, 5, 2, 0.5, np.eye(3), np.zeros(3), np.zeros(3), e32, e32,
                           d64)
    with pytest.raises(ValueError, match="range"):
        NATIVE.camera_rays(0, 11, 5, 2, 0.5, np.eye(3), np.zeros(3), np.zeros(3), e32, e32,
                           np.empty((11, 3)))
    i32, f64 = np.zeros(4, np.int32), np.zeros(4)
    one = np.zeros(1, np.int64)
    with pytest.raises(ValueError, match="occluded"):  # 4 hard pairs, 3 answers
        NATIVE.accumulate(1, one, np.zeros(1, np.int32), np.zeros(1, np.uint8), np.zeros(0),
                          np.zeros((1, 3)), np.zeros(3), np.ones((1, 3)), 4, i32, i32, f64, f64,
                          4, np.zeros(3, np.int32), np.ones(4, np.float32), np.zeros(0),
                          np.zeros(0, np.int64), np.zeros(0), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="range"):  # a pair's pixel outside the hits
        NATIVE.accumulate(1, one, np.zeros(1, np.int32), np.zeros(1, np.uint8), np.zeros(0),
                          np.zeros((1, 3)), np.zeros(3), np.ones((1, 3)), 1,
                          np.array([5], np.int32), np.zeros(1, np.int32), np.ones(1),
                          np.ones(1), 0, np.zeros(0, np.int32), np.zeros(0, np.float32),
                          np.zeros(0), np.zeros(0, np.int64), np.zeros(0), np.zeros((1, 3)))
