"""The soft level's lux_err is a promise: 2 lux_err cover the exact penumbra at least 95 % of
the time (benchmarks/softcov.py measures it at length; here a few hundred seeded estimates
per case, on the compiled and the numpy ray builder). The plain standard error of 8
scramblings covered a half-plane penumbra 76–91 % of the time at 16–256 samples, and a
tiny occluder that no sample hit got an error of exactly 0."""

import math

import numpy as np
import pytest

from tests.geometry.penumbra_exact import (
    AMBER,
    GEL,
    Case,
    coverage,
    estimates,
    lens_fraction,
    scene_of,
)
from tests.native_paths import both_paths
from twin import geometry as g
from twin.fidelity import predict_at_fidelity
from twin.raycast import base
from twin.sampling import disc_samples, kernel_peak
from twin.scene import Lamp, Scene, Target

ray_builder = both_paths(base, "ray_builder", "twin._native.rays")

CASES = {
    "half-plane": Case("half-plane", "half"),
    "coloured lamp through a gel": Case("gel", "half", kt=GEL, color=AMBER),
    "coloured lamp, disc occluder": Case("disc", "disc", span=(0.0, 0.98), color=AMBER),
    "huge lamp": Case("huge", "half", radius=3.0),
    "2 cm under a 3 mm occluder": Case("close", "disc", z_o=(0.02, 0.02), b=0.3,
                                       span=(0.0, 0.98)),
    "tiny occluder": Case("tiny", "disc", b=0.02, span=(0.0, 0.8)),
}
CELLS = [("half-plane", 16), ("half-plane", 64), ("coloured lamp through a gel", 64),
         ("coloured lamp, disc occluder", 16), ("huge lamp", 64),
         ("2 cm under a 3 mm occluder", 64), ("tiny occluder", 64)]


@pytest.mark.parametrize("name,samples", CELLS)
def test_two_lux_err_cover_the_exact_penumbra(name, samples):
    """200 estimates (25 receivers × 8 seeds): the old error covered 9–86 % of these."""
    err, bar, full = estimates(CASES[name], samples, 1, 25, 8, "embree", rng_seed=7)
    assert np.all(np.isfinite(bar)) and np.all(bar >= 0)
    assert coverage(err, bar, full, 2.0) >= 0.95
    assert np.mean(np.abs(err) > 0) > 0.5  # there were errors to cover
    if name != "tiny occluder":  # there the bar is the rule of three, the error tiny
        assert np.mean(bar) <= 2.5 * np.sqrt(np.mean(err ** 2))  # not absurdly wide


def test_coverage_on_the_float64_caster():
    err, bar, full = estimates(CASES["half-plane"], 64, 1, 20, 6, "numpy", rng_seed=8)
    assert coverage(err, bar, full, 2.0) >= 0.95 and np.mean(np.abs(err) > 0) > 0.5


H, A, I0 = 2.0, 0.3, 1000.0


def _on_axis(occluder, n_targets=1, radius=A):
    lamp = Lamp("disc", (0.0, 0.0, H), (0.0, 0.0, -1.0), I0, radius_m=radius)
    sc = Scene((lamp,), tuple(Target(f"t{i}", (0.0, 0.0, 0.0)) for i in range(n_targets)))
    return sc, occluder, predict_at_fidelity(sc, None, "direct").lux


def test_a_tiny_occluder_no_sample_hits_still_gets_the_rule_of_three():
    """A disc occluder covering 0.11 % of the lamp, on the axis; with 16 samples none hits
    it (the estimate is the unshadowed value exactly): lux_err is half the 95 % bound on the
    part no sample saw, −ln 0.05/(2M) of the unshadowed lux times the kernel's peak over its
    mean, (a² + h²)/h² on the axis (within the sampled mean's few %)."""
    b = 0.01 * 1.0 / H  # projects to 0.01 m on the lamp's plane
    occ = g.transformed(g.disc(b, 64), g.transform_matrix((0.0, 0.0, 1.0)))
    sc, mesh, full = _on_axis(occ)
    p = predict_at_fidelity(sc, mesh, "soft", samples=16, seed=3)
    assert p.lux[0] == pytest.approx(full[0], rel=1e-12)  # no sample hit it
    rule = -math.log(0.05) / (2 * 16) * full[0] * (A * A + H * H) / (H * H)
    assert p.lux_err[0] == pytest.approx(rule, rel=0.05)
    exact = full[0] * (1 - lens_fraction(A, H, np.zeros((1, 2)), np.zeros((1, 2)),
                                         np.array([0.01]))[0])
    assert abs(p.lux[0] - exact) <= 2 * p.lux_err[0]


def test_unobstructed_points_keep_a_zero_bar():
    """Whole disc in view and its cone clear of every box: nothing can be in the way, the
    bar stays exactly 0 — also standing on a floor (behind the receiver's surface)."""
    far = g.transformed(g.box((1.0, 1.0, 1.0)), g.transform_matrix((5.0, 5.0, 1.0)))
    floor = g.quad((10.0, 10.0))
    for mesh in (far, g.combine([far, floor])):
        sc, _, full = _on_axis(mesh, 3)
        for n in (16, 64):
            p = predict_at_fidelity(sc, mesh, "soft", samples=n)
            assert np.all(p.lux_err == 0.0) and np.allclose(p.lux, full, rtol=1e-12)


def test_lit_next_to_an_occluder_and_umbra_get_the_bound():
    """All samples lit but the cone passes an occluder's box, or all blocked: the bar is the
    rule of three (the part no sample saw could differ), never 0, never more."""
    rng = np.random.default_rng(5)
    for span in ((1.05, 1.4), (-1.4, -1.05)):
        sc, mesh, exact, full = scene_of(Case("edge", "half", span=span), rng, 10)
        p = predict_at_fidelity(sc, mesh, "soft", samples=64)
        assert np.allclose(p.lux, exact, rtol=0, atol=1e-9 * full.max())
        rule = -math.log(0.05) / (2 * 64) * full
        assert np.all(p.lux_err > 0.9 * rule) and np.all(p.lux_err < 1.5 * rule)


EXTREMES = [
    ("near a huge lamp", dict(radius=100.0, h=1e-6, z_o=5e-7)),
    ("tiny lamp", dict(radius=1e-9, h=2.0, z_o=1.0)),
    ("km scale", dict(radius=300.0, h=2000.0, z_o=1000.0)),
    ("occluder at the receiver", dict(radius=0.3, h=2.0, z_o=1e-6)),
]


@pytest.mark.parametrize("name,kw", EXTREMES, ids=[e[0] for e in EXTREMES])
@pytest.mark.parametrize("samples", [1, 3, 16])
def test_no_nan_inf_or_negative_at_extremes(name, kw, samples):
    r, h, z_o = kw["radius"], kw["h"], kw["z_o"]
    lamp = Lamp("l", (0.0, 0.0, h), (0.0, 0.0, -1.0), I0, radius_m=r, color=AMBER)
    size = 4 * (r + h)
    gel = g.SurfaceMaterial(reflectance=(0.0,) * 3, transmittance=GEL)
    half = g.transformed(g.transformed(g.quad((size, size), gel),  # edge along y, over 0
                                       g.transform_matrix((size / 2, 0.0, 0.0))),
                         g.transform_matrix((0.0, 0.0, z_o), (0, 0, 31)))
    targets = (Target("under", (0.0, 0.0, 0.0)), Target("off", (0.3 * r, -0.2 * r, 0.0)),
               Target("grazing", (0.1 * r, 0.0, 0.0), (1.0, 0.0, 0.0)),
               Target("behind", (0.0, 0.0, 2 * h), (0.0, 0.0, -1.0)))
    p = predict_at_fidelity(Scene((lamp,), targets), half, "soft", samples=samples, seed=1)
    full = predict_at_fidelity(Scene((lamp,), targets), None, "direct").lux
    for v in (p.lux, p.lux_err, p.rgb):
        assert np.all(np.isfinite(v)) and np.all(v >= 0)
    assert np.all(p.lux <= full * (1 + 1e-12))
    assert np.all(p.lux_err <= 0.5 * full + 1e-300)  # at most half the range


def test_chooser_meets_its_tolerance_on_exact_penumbrae():
    """--tolerance 0.05 on a half-plane's penumbra: every target within 5 % of the exact
    lux where it is at least a tenth of the unshadowed value; the dimmer ones may stop at
    the 4096-sample cap, and then lux_err says how far off they may be."""
    rng = np.random.default_rng(11)
    sc, mesh, exact, full = scene_of(Case("half-plane", "half", span=(-0.8, 0.95)), rng, 12)
    p = predict_at_fidelity(sc, mesh, "soft", tolerance=0.05, seed=2)
    seen = exact > 0.1 * full
    assert seen.sum() >= 8
    assert np.all(np.abs(p.lux - exact)[seen] <= 0.05 * exact[seen])
    assert np.all(np.abs(p.lux - exact) <= np.maximum(0.05 * exact, 2 * p.lux_err))
    assert 64 < p.choices["soft_samples"] <= 4096


def test_kernel_peak_bounds_the_disc_kernel():
    """The bound against the kernel's largest value on 40 000 disc points, for receivers in
    front, off axis, tilted; equal to it on the axis facing the disc."""
    rng = np.random.default_rng(2)
    aim = np.array([0.0, 0.0, -1.0])
    xy = disc_samples(40000, "random", rng)
    for _ in range(30):
        r = rng.uniform(0.05, 3.0)
        p = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-2.0, 1.9)])
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        q = np.column_stack([r * xy, np.full(len(xy), 2.0)])
        v = q - p
        d = np.linalg.norm(v, axis=1)
        w = np.clip(-(v @ aim) / d, 0, 1) * np.clip(v @ n / d, 0, 1) / d ** 2
        peak = kernel_peak(p[None], n[None], np.array([[0.0, 0.0, 2.0]]), aim[None],
                           np.array([r]))[0]
        assert peak >= w.max() * (1 - 1e-12)
    on_axis = kernel_peak(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]),
                          np.array([[0.0, 0.0, 2.0]]), aim[None], np.array([0.3]))[0]
    assert on_axis == pytest.approx(1 / 4.0, rel=1e-14)  # cos θ_e cos θ_r / d² at the foot
