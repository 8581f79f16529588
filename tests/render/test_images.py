"""Image tests: what each pixel should show follows from geometry worked out here (a pinhole
written by hand, ray-plane intersections, the closed-form point-source illuminance), not
from the renderer. Small images keep them fast."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tests.render.pinhole import hit_plane, pixel_dirs, project
from twin import geometry as geo
from twin.render import RenderOptions, render
from twin.render.camera import Camera
from twin.render.tonemap import srgb_encode, to_8bit
from twin.scene import Lamp, Scene

#: hit points come from Embree in float32
F32 = 1e-5
WHITE = geo.SurfaceMaterial(reflectance=(0.8, 0.8, 0.8))


def wall_y(y: float, size: float = 20.0, material=WHITE) -> geo.Mesh:
    """A wall in the plane y = const facing −y (toward a camera at smaller y)."""
    q = geo.quad((size, size), material, "wall")
    return geo.transformed(q, geo.transform_matrix((0.0, y, 0.0), (90.0, 0.0, 0.0)))


def floor(size: float = 20.0, material=WHITE) -> geo.Mesh:
    return geo.quad((size, size), material, "floor")


def cam(pos, at, fov_deg, w, h, up=(0.0, 0.0, 1.0)) -> Camera:
    return Camera("t", tuple(pos), tuple(at), up, math.radians(fov_deg), w, h, 1.0)


# -- 1. a lamp's cone on a white wall -----------------------------------------------------
@pytest.mark.parametrize("cone_deg", [12.0, 25.0])
def test_cone_disc_has_the_projected_radius(cone_deg):
    """Camera at the lamp, looking along the aim at a wall: the lit disc's angular radius is
    the cone's half-angle, so its edge lies tan δ / tan(fov/2) · W/2 px from the centre."""
    w = h = 121
    fov = 70.0
    lamp = Lamp("spot", (0.0, 0.0, 1.5), (0.0, 1.0, 0.0), 1000.0, concentration=0.0,
                cone=math.radians(cone_deg))
    c = cam((0.0, 0.0, 1.5), (0.0, 5.0, 1.5), fov, w, h)
    res = render(Scene((lamp,), ()), wall_y(5.0), c, RenderOptions(level="direct"))
    lum = res.luminance[..., 1]
    lit = lum > 0.5 * lum.max()
    r_px = math.tan(math.radians(cone_deg)) / math.tan(math.radians(fov / 2)) * w / 2
    centre = (w - 1) / 2
    row = lit[h // 2]
    cols = np.flatnonzero(row)
    # the edge lies between the last lit and first dark pixel centre: within a pixel
    assert abs((cols.max() + 0.5) - (centre + r_px)) <= 1.0
    assert abs((cols.min() - 0.5) - (centre - r_px)) <= 1.0
    # and the lit area is the disc's (a ring of pixels of tolerance)
    assert abs(lit.sum() - math.pi * r_px**2) <= 2 * math.pi * r_px * 1.0


def test_cone_seen_obliquely_every_pixel_where_geometry_says():
    """An oblique camera: a pixel is lit iff its ray meets the wall inside the lamp's cone
    (angle to the aim ≤ δ), except within 1.5 px of the edge; lit values are I cos θ/d² ρ/π."""
    w, h, fov = 96, 64, 60.0
    lp = np.array([0.5, 0.0, 2.0])
    aim = np.array([0.2, 1.0, -0.1])
    aim /= np.linalg.norm(aim)
    delta = math.radians(18.0)
    lamp = Lamp("spot", tuple(lp), tuple(aim), 2000.0, concentration=0.0, cone=delta)
    cpos, cat = (-2.0, 0.5, 1.2), (0.8, 5.0, 1.6)
    res = render(Scene((lamp,), ()), wall_y(5.0), cam(cpos, cat, fov, w, h),
                 RenderOptions(level="direct"))
    d = pixel_dirs(cpos, cat, fov, w, h)
    x, _ = hit_plane(cpos, d, (0.0, 5.0, 0.0), (0.0, 1.0, 0.0))
    v = x - lp
    dist = np.linalg.norm(v, axis=2)
    ang = np.arccos(np.clip(v @ aim / dist, -1, 1))
    # angular size of one pixel seen from the lamp, roughly: pixel footprint / distance
    px = np.linalg.norm(x[:, 1:] - x[:, :-1], axis=2).mean() / dist.mean()
    inside = ang < delta - 1.5 * px
    outside = ang > delta + 1.5 * px
    lum = res.luminance[..., 1]
    expect = 2000.0 * (v[..., 1] / dist) / dist**2 * 0.8 / math.pi  # cos θ = n·(−v)/d, n=−y
    assert inside.sum() > 200 and outside.sum() > 200
    np.testing.assert_allclose(lum[inside], expect[inside], rtol=F32)
    assert np.all(lum[outside] == 0.0)


# -- 2. the specular highlight ---------------------------------------------------------------
def test_specular_highlight_where_the_halfway_vector_says():
    """A shiny black sphere: the brightest pixel is the image of the sphere point whose
    normal is the halfway vector H = unit(L + V) (found here by fixed-point iteration)."""
    centre, radius = np.array([0.0, 4.0, 1.0]), 0.6
    mat = geo.SurfaceMaterial(reflectance=(0.0, 0.0, 0.0), k_s=1.0, n_s=400.0)
    sph = geo.transformed(geo.sphere(radius, 5, mat, "ball"),
                          geo.transform_matrix(tuple(centre)))
    lp = np.array([2.5, 1.0, 3.0])
    lamp = Lamp("bulb", tuple(lp), (0.0, 0.0, -1.0), 500.0, concentration=0.0)
    cpos, cat = np.array([-0.6, 0.0, 1.3]), centre
    w = h = 161
    fov = 30.0
    res = render(Scene((lamp,), ()), sph, cam(cpos, cat, fov, w, h),
                 RenderOptions(level="direct"))
    p = centre + radius * np.array([0.0, -1.0, 0.0])
    for _ in range(200):
        hv = (lp - p) / np.linalg.norm(lp - p) + (cpos - p) / np.linalg.norm(cpos - p)
        p = centre + radius * hv / np.linalg.norm(hv)
    j, i = project(cpos, cat, fov, w, h, p)
    lum = res.luminance[..., 1]
    ii, jj = np.unravel_index(np.argmax(lum), lum.shape)
    assert math.hypot(jj - j, ii - i) <= 1.5
    # the peak is k_s E⊥/π at N·H = 1, E⊥ = I/d²; the brightest pixel's centre misses that
    # point by up to half a pixel diagonal, where the lobe (N·H)^400 has already fallen by
    # several per cent (here 2 %): so the pixel is checked against the model on its own ray
    # through the true sphere, which only the mesh's facets (smooth-shaded) can move
    e_perp = 500.0 / np.sum((lp - p) ** 2)
    assert 0.9 * e_perp / math.pi < lum.max() <= e_perp / math.pi * 1.001
    ray = pixel_dirs(cpos, cat, fov, w, h)[ii, jj]
    oc = cpos - centre
    t = -(ray @ oc) - math.sqrt((ray @ oc) ** 2 - (oc @ oc - radius**2))  # the near hit
    q = cpos + t * ray
    n = (q - centre) / radius
    hq = (lp - q) / np.linalg.norm(lp - q) - ray
    want = 500.0 / np.sum((lp - q) ** 2) * (n @ hq / np.linalg.norm(hq)) ** 400.0 / math.pi
    # 0.2 %: the smooth-shaded normals of the icosphere (faces θ ≈ 2°) deviate from the
    # sphere's by ~θ²/8 ≈ 1.5e-4 rad, which moves (N·H)^400 by ~400 · 0.01 · 1.5e-4 = 0.06 %
    # this close to the peak; float32 ray hits add less (measured: 0.06 %)
    assert lum.max() == pytest.approx(want, rel=2e-3)


# -- 3. a red gel -----------------------------------------------------------------------------
@pytest.mark.parametrize("caster", ["embree", "numpy"])
def test_red_gel_turns_the_lit_region_red(caster):
    """A gel k_t = (0.9, 0, 0) in front of a white lamp: on the wall behind it L = ρ·0.9·E/π in
    red and 0 in green and blue; beside it white light ρE/π; E = I cos θ/d² by hand."""
    w, h, fov = 80, 60, 50.0
    lp = np.array([0.0, 0.0, 1.0])
    lamp = Lamp("bulb", tuple(lp), (0.0, 1.0, 0.0), 800.0, concentration=0.0)
    gel_mat = geo.SurfaceMaterial(reflectance=(0.05, 0.05, 0.05),
                                  transmittance=(0.9, 0.0, 0.0))
    gel = geo.transformed(geo.quad((0.4, 0.4), gel_mat, "gel"),
                          geo.transform_matrix((0.3, 1.0, 1.0), (90.0, 0.0, 0.0)))
    mesh = geo.combine([wall_y(3.0), gel])
    cpos, cat = (-1.0, -1.0, 1.2), (0.5, 3.0, 1.0)
    res = render(Scene((lamp,), ()), mesh, cam(cpos, cat, fov, w, h),
                 RenderOptions(level="shadows", caster=caster))
    d = pixel_dirs(cpos, cat, fov, w, h)
    x, t_wall = hit_plane(cpos, d, (0.0, 3.0, 0.0), (0.0, 1.0, 0.0))
    # does the camera see the gel, and is the lamp→wall segment through the gel?
    xg, _ = hit_plane(cpos, d, (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
    seen_gel = (np.abs(xg[..., 0] - 0.3) < 0.22) & (np.abs(xg[..., 2] - 1.0) < 0.22)
    s = (1.0 - lp[1]) / (x[..., 1] - lp[1])  # where the segment crosses y = 1
    cross = lp + s[..., None] * (x - lp)
    du, dv = np.abs(cross[..., 0] - 0.3), np.abs(cross[..., 2] - 1.0)
    in_gel = (du < 0.2 - 0.01) & (dv < 0.2 - 0.01) & ~seen_gel
    clear = ((du > 0.2 + 0.01) | (dv > 0.2 + 0.01)) & ~seen_gel
    v = x - lp
    dist = np.linalg.norm(v, axis=2)
    e = 800.0 * (v[..., 1] / dist) / dist**2
    lum = res.luminance
    assert in_gel.sum() > 50 and clear.sum() > 500
    np.testing.assert_allclose(lum[in_gel][:, 0], 0.8 * 0.9 * e[in_gel] / math.pi, rtol=F32)
    assert np.all(lum[in_gel][:, 1:] == 0.0)
    for k in range(3):
        np.testing.assert_allclose(lum[clear][:, k], 0.8 * e[clear] / math.pi, rtol=F32)
    img = res.image()
    assert np.all(img[in_gel][:, 0] > 0) and np.all(img[in_gel][:, 1:] == 0)


def test_red_gel_at_the_soft_level_with_a_disc_lamp():
    """The red gel again, lit by a disc lamp (radius r = 2 cm) at the soft level: where every
    segment from the disc to the wall crosses the gel (the gel's square less r and 1 cm)
    the light is exactly ρ·0.9·E/π in red and 0 in green and blue; where none does, ρE/π in
    every channel; E = I cos θ/(d² + r²), the twin's disc regularisation, by hand."""
    w, h, fov = 80, 60, 50.0
    lp = np.array([0.0, 0.0, 1.0])
    r = 0.02
    lamp = Lamp("disc", tuple(lp), (0.0, 1.0, 0.0), 800.0, concentration=0.0, radius_m=r)
    gel_mat = geo.SurfaceMaterial(reflectance=(0.05, 0.05, 0.05),
                                  transmittance=(0.9, 0.0, 0.0))
    gel = geo.transformed(geo.quad((0.4, 0.4), gel_mat, "gel"),
                          geo.transform_matrix((0.3, 1.0, 1.0), (90.0, 0.0, 0.0)))
    mesh = geo.combine([wall_y(3.0), gel])
    cpos, cat = (-1.0, -1.0, 1.2), (0.5, 3.0, 1.0)
    res = render(Scene((lamp,), ()), mesh, cam(cpos, cat, fov, w, h),
                 RenderOptions(level="soft", samples=16))
    d = pixel_dirs(cpos, cat, fov, w, h)
    x, _ = hit_plane(cpos, d, (0.0, 3.0, 0.0), (0.0, 1.0, 0.0))
    xg, _ = hit_plane(cpos, d, (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
    seen_gel = (np.abs(xg[..., 0] - 0.3) < 0.22) & (np.abs(xg[..., 2] - 1.0) < 0.22)
    s = (1.0 - lp[1]) / (x[..., 1] - lp[1])  # where the centre's segment crosses y = 1
    cross = lp + s[..., None] * (x - lp)
    du, dv = np.abs(cross[..., 0] - 0.3), np.abs(cross[..., 2] - 1.0)
    # a disc point moves the crossing by at most r (1 − s) < r: keep r + 1 cm away
    in_gel = (du < 0.2 - r - 0.01) & (dv < 0.2 - r - 0.01) & ~seen_gel
    clear = ((du > 0.2 + r + 0.01) | (dv > 0.2 + r + 0.01)) & ~seen_gel
    v = x - lp
    dist = np.linalg.norm(v, axis=2)
    e = 800.0 * (v[..., 1] / dist) / (dist**2 + r**2)
    lum = res.luminance
    assert in_gel.sum() > 50 and clear.sum() > 500
    np.testing.assert_allclose(lum[in_gel][:, 0], 0.8 * 0.9 * e[in_gel] / math.pi, rtol=F32)
    assert np.all(lum[in_gel][:, 1:] == 0.0)
    for k in range(3):
        np.testing.assert_allclose(lum[clear][:, k], 0.8 * e[clear] / math.pi, rtol=F32)


# -- 4. an occluder's shadow ---------------------------------------------------------------
@pytest.mark.parametrize("level, caster", [("shadows", "embree"), ("soft", "embree"),
                                           ("shadows", "numpy")])
def test_occluder_shadow_falls_where_geometry_says(level, caster):
    """A square card 0.4 m wide at height 1 m under a point lamp at 3 m (straight above its
    centre, offset card): on the floor the umbra is the card scaled by H/(H − z) = 1.5 about
    the lamp's foot. Floor pixels further than 2 cm inside/outside it are 0 / E by hand."""
    w, h, fov = 90, 70, 60.0
    lp = np.array([0.2, 0.1, 3.0])
    lamp = Lamp("bulb", tuple(lp), (0.0, 0.0, -1.0), 900.0, concentration=0.0)
    card_c = np.array([0.5, 0.3, 1.0])
    card = geo.transformed(geo.quad((0.4, 0.4), geo.SurfaceMaterial(reflectance=(0.1,) * 3),
                                    "card"),
                           geo.transform_matrix(tuple(card_c), (0.0, 0.0, 17.0)))
    mesh = geo.combine([floor(), card])
    cpos, cat = (1.8, -1.6, 2.6), (0.65, 0.4, 0.0)
    res = render(Scene((lamp,), ()), mesh, cam(cpos, cat, fov, w, h),
                 RenderOptions(level=level, caster=caster))
    d = pixel_dirs(cpos, cat, fov, w, h)
    x, _ = hit_plane(cpos, d, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    # the umbra: the card's square (rotated 17°) scaled 1.5 about the lamp's foot
    k = lp[2] / (lp[2] - card_c[2])
    foot = lp[:2]
    sc = foot + k * (card_c[:2] - foot)
    a = math.radians(17.0)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    local = (x[..., :2] - sc) @ rot.T
    half = k * 0.2
    cheb = np.max(np.abs(local), axis=2)
    # pixels that see the card itself: the ray meets the card's plane inside the square
    xc, _ = hit_plane(cpos, d, tuple(card_c), (0.0, 0.0, 1.0))
    on_card = np.max(np.abs((xc[..., :2] - card_c[:2]) @ rot.T), axis=2) < 0.2 + 0.02
    shadow = (cheb < half - 0.02) & ~on_card
    lit = (cheb > half + 0.02) & ~on_card
    v = x - lp
    dist = np.linalg.norm(v, axis=2)
    e = 900.0 * (-v[..., 2] / dist) / dist**2
    lum = res.luminance[..., 1]
    assert shadow.sum() > 100 and lit.sum() > 1000
    assert np.all(lum[shadow] == 0.0)
    np.testing.assert_allclose(lum[lit], 0.8 * e[lit] / math.pi, rtol=F32)


# -- 5. refraction ---------------------------------------------------------------------------
def test_glass_slab_shifts_the_cone_edge_by_snell():
    """Through a tilted glass slab (η = 1.5, thickness t) a ray crossing at incidence φ is
    displaced sideways by t sin φ (1 − cos φ/√(η² − sin² φ)); the cone edge on the wall moves
    in the image to the column whose displaced ray meets it (solved here by root finding)."""
    w, h, fov = 201, 21, 40.0
    eta, t_slab, tilt = 1.5, 0.3, math.radians(30.0)
    delta = math.radians(8.0)
    wall_d = 5.0
    lamp = Lamp("spot", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1000.0, concentration=0.0,
                cone=delta)
    glass = geo.SurfaceMaterial(reflectance=(0.0, 0.0, 0.0), transmittance=(1.0, 1.0, 1.0),
                                refractive_index=eta)
    slab = geo.transformed(geo.box((3.0, t_slab, 3.0), glass, "slab"),
                           geo.transform_matrix((0.0, 2.0, 0.0), (0.0, 0.0, math.degrees(tilt))))
    # the lamp sees the wall straight (no shadow through glass for the lamp: move it aside)
    mesh = geo.combine([wall_y(wall_d), slab])
    cpos = (0.0, 0.0, 0.0)
    c = cam(cpos, (0.0, wall_d, 0.0), fov, w, h)
    res_glass = render(Scene((lamp,), ()), mesh, c, RenderOptions(level="direct"))
    lum = res_glass.luminance[h // 2, :, 1]
    lit = np.flatnonzero(lum > 0.5 * lum.max())
    x_edge = wall_d * math.tan(delta)  # the right edge of the cone on the wall

    def wall_x(alpha: float) -> float:
        phi = alpha + tilt  # incidence: the slab normal is turned by −tilt from +y
        shift = t_slab * math.sin(phi) * (1 - math.cos(phi) / math.sqrt(eta**2
                                                                         - math.sin(phi)**2))
        return wall_d * math.tan(alpha) - shift / math.cos(alpha) - x_edge

    alpha = brentq(wall_x, -0.3, 0.5)
    col = (math.tan(alpha) / math.tan(math.radians(fov / 2)) + 1) * w / 2 - 0.5
    assert abs((lit.max() + 0.5) - col) <= 1.0
    # and the unrefracted edge would be several pixels away: the test can tell
    col0 = (math.tan(delta) / math.tan(math.radians(fov / 2)) + 1) * w / 2 - 0.5
    assert abs(col - col0) > 3


def test_total_internal_reflection_inside_glass():
    """A camera inside a glass block (η = 1.5) looking at its face at 60° incidence sees
    nothing through it (sin 60° · 1.5 > 1: TIR) and, at 20°, the lit wall beyond."""
    glass = geo.SurfaceMaterial(reflectance=(0.0, 0.0, 0.0), transmittance=(1.0, 1.0, 1.0),
                                refractive_index=1.5)
    block = geo.box((20.0, 2.0, 20.0), glass, "block")  # y ∈ [−1, 1]
    lamp = Lamp("bulb", (0.0, 3.0, 0.0), (0.0, 1.0, 0.0), 100.0, concentration=0.0)
    mesh = geo.combine([wall_y(5.0, 40.0), block])
    out = []
    for ang in (20.0, 60.0):
        a = math.radians(ang)
        c = cam((0.0, 0.0, 0.0), (math.sin(a), math.cos(a), 0.0), 1.0, 1, 1)
        res = render(Scene((lamp,), ()), mesh, c, RenderOptions(level="direct"))
        out.append(float(res.luminance[0, 0, 1]))
    assert out[0] > 0 and out[1] == 0.0


# -- tone mapping ---------------------------------------------------------------------------
def test_exposure_maps_the_stated_luminance_to_white():
    lum = np.array([[[100.0, 100.0, 100.0], [50.0, 50.0, 50.0], [400.0, 0.0, 0.0]]])
    img = to_8bit(lum, 100.0, "linear")
    assert img[0, 0].tolist() == [255, 255, 255]
    assert img[0, 1, 0] == round(255 * float(srgb_encode(0.5)))  # 188
    assert img[0, 2].tolist() == [255, 0, 0]
    rh = to_8bit(lum, 100.0, "reinhard")
    assert rh[0, 0].tolist() == [255, 255, 255]  # white stays white
    assert rh[0, 1, 0] == round(255 * float(srgb_encode(2 * 0.5 / 1.5)))


# -- 6. bounce light ------------------------------------------------------------------------
def test_bounce_inside_an_integrating_sphere():
    """Camera and bare bulb at the centre of a sphere of reflectance ρ: every wall point gets
    E_d = I/R² directly and E_d (ρ + ρ² + ρ³) after 3 bounces, so every pixel shows
    L = ρ E_d (1 + ρ + ρ² + ρ³)/π — the gather lattice and its interpolation must keep that.
    With the bulb at the centre every path meets E_d at every bounce, so the gather has no
    noise: what is left is the icosphere's faceting (4 subdivisions: 0.2 % at worst,
    measured), and each pixel is held to 1 % (it was 20 %, a bound for noise this scene does
    not have)."""
    rho, radius, i0 = 0.5, 2.0, 400.0
    mat = geo.SurfaceMaterial(reflectance=(rho,) * 3)
    room = geo.sphere(radius, 4, mat, "sphere")
    lamp = Lamp("bulb", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), i0, concentration=0.0)
    c = cam((0.0, 0.0, 0.0), (1.0, 0.3, 0.2), 70.0, 48, 32)
    res = render(Scene((lamp,), ()), room, c,
                 RenderOptions(level="bounce", bounces=3, bounce_samples=64, bounce_stride=6))
    e_d = i0 / radius**2
    want = rho * e_d * (1 + rho + rho**2 + rho**3) / math.pi
    lum = res.luminance[..., 1]
    direct_only = rho * e_d / math.pi
    assert lum.mean() == pytest.approx(want, rel=0.005)
    assert np.all(lum > direct_only * 1.5)  # every pixel got its indirect share
    assert np.all(np.abs(lum / want - 1) < 0.01)
