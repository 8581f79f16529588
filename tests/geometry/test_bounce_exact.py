"""Bounce light and its error bar against integrating spheres with exact answers.

A sphere of radius R and reflectance ρ_c per RGB channel, a lamp of flux Φ inside: every wall
point gets E_u,c = ρ_c Φ/(A(1 − ρ_c)) of interreflected light (A = 4πR²), whatever the
lamp's distribution, because from a sphere's wall every other wall element subtends the same
share dA/A. A receiver inside that faces away from the lamp sees wall of radiance
ρ_c (E_dir + E_u,c)/π:

- an isotropic bulb I0 at the centre: E_dir = E_d = I0/R² on every wall point, so
  E_c = ρ_c E_d/(1 − ρ_c), the j-th bounce E_d ρ_c^j (250 lx at ρ = 0.5, R = 2 m, 1000 cd);
- a Lambertian disc lamp (c = 1, Φ = π I0) at the centre aimed up, and a receiver below the
  centre facing down: it sees only unlit wall, so E_c = ρ_c E_u,c = ρ_c² I0/(4R²(1 − ρ_c)),
  the j-th bounce (Φ/A) ρ_c^j from j = 2 on.

lux = LUMA·E. The icosphere (5 subdivisions, 20480 faces) has 0.03 % less area than the
sphere, which shows against error bars of 0.01 %: the exact values are scaled by the area
ratio (:func:`area_ratio`).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import twin.bounce_native as bounce_native
import twin.direct as kernel
import twin.raycast.base as rays
from rig.cli import main
from tests.native_paths import both_paths
from twin import geometry as g
from twin.direct import LUMA
from twin.fidelity import predict_at_fidelity
from twin.scene import Lamp, Scene, Target

R, I0 = 2.0, 1000.0
SUBDIVISIONS = 5
native = both_paths(kernel, "native", "twin._native.warn, .rays and .bounce",
                    also=(rays, bounce_native))

#: name → (reflectance, lamp), the lamp "bulb" (isotropic) or "disc" (Lambertian, r = 5 cm)
SPHERES = {
    "grey-0.5": ((0.5, 0.5, 0.5), "bulb"),
    "grey-0.7": ((0.7, 0.7, 0.7), "bulb"),
    "grey-0.7-disc": ((0.7, 0.7, 0.7), "disc"),
    "saturated": ((0.9, 0.1, 0.1), "bulb"),
}


def exact_rgb(rho, lamp: str, first: int = 1, last: float = np.inf) -> np.ndarray:
    """Per channel [lx]: bounces first..last of the receiver's series (all by default)."""
    r = np.asarray(rho, float)
    if lamp == "disc":  # Φ/A ρ^j from j = 2 on
        scale, first = I0 / (4 * R * R), max(first, 2)
    else:  # E_d ρ^j from j = 1 on
        scale = I0 / (R * R)
    upto = 0.0 if last == np.inf else r ** (last + 1)
    return scale * (r ** first - upto) / (1.0 - r)


def exact_lux(rho, lamp: str, **kw) -> float:
    return float(exact_rgb(rho, lamp, **kw) @ LUMA)


def test_the_exact_answers_of_the_issue():
    assert exact_lux((0.5,) * 3, "bulb") == pytest.approx(250.0)
    assert exact_lux((0.9, 0.1, 0.1), "bulb") == pytest.approx(500.0, abs=0.5)
    assert exact_lux((0.5,) * 3, "bulb", last=3) == pytest.approx(218.75)


def area_ratio(mesh: g.Mesh) -> float:
    """4πR² over the icosphere's area: a closed room's average illuminance is
    Φ/(S(1 − ρ)) (per channel), so the icosphere's exact answer is the sphere's times this
    (1.0003 at 5 subdivisions; measured against 100 bounces: within 1e-5)."""
    t = mesh.triangles
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
    return 4.0 * np.pi * R * R / float(area)


def lamp_of(kind: str) -> Lamp:
    if kind == "disc":
        return Lamp("disc", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), I0, concentration=1.0,
                    radius_m=0.05)
    return Lamp("bulb", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), I0, concentration=0.0)


def sphere_mesh(rho, subdivisions: int = SUBDIVISIONS) -> g.Mesh:
    return g.sphere(R, subdivisions, g.SurfaceMaterial(reflectance=tuple(rho)))


def receivers(kind: str, n: int, rng: np.random.Generator) -> tuple[Target, ...]:
    """n receivers that see no lamp: below the disc facing down, or anywhere facing away
    from the bulb (the exact answer is the same at each)."""
    out = []
    for i in range(n):
        if kind == "disc":
            p = np.append(rng.uniform(-0.8, 0.8, 2), rng.uniform(-1.2, -0.1))
            nrm = np.array([0.0, 0.0, -1.0])
        else:
            p = rng.normal(size=3)
            p *= rng.uniform(0.2, 1.5) / np.linalg.norm(p)
            nrm = p + 0.5 * np.linalg.norm(p) * rng.normal(size=3)  # tilted, still away
            nrm *= np.sign(nrm @ p)
        out.append(Target(f"r{i}", tuple(p), tuple(nrm / np.linalg.norm(nrm))))
    return tuple(out)


def config_text(rho, kind: str) -> str:
    lamp = ('position = [0.0, 0.0, 0.0]\naim_at = [0.0, 0.0, 1.0]\nintensity_cd = 1000.0\n'
            'concentration = 1.0\nradius_m = 0.05' if kind == "disc" else
            'position = [0.0, 0.0, 0.0]\naim_at = [0.0, 0.0, -1.0]\nintensity_cd = 1000.0\n'
            'concentration = 0.0')
    target = ('position = [0.0, 0.0, -0.5]\nnormal = [0.0, 0.0, -1.0]' if kind == "disc" else
              'position = [0.0, 0.0, 0.5]\nnormal = [0.0, 0.0, 1.0]')
    return (f'[scene]\n\n[[scene.meshes]]\nname = "sphere"\nprimitive = "sphere"\n'
            f'radius = {R}\nsubdivisions = {SUBDIVISIONS}\nreflectance = {list(rho)}\n\n'
            f'[[lamps]]\nname = "{kind}"\n{lamp}\n\n[[targets]]\nname = "away"\n{target}\n')


def predict_json(tmp_path, capsys, rho, kind: str, *options: str) -> dict:
    cfg = tmp_path / "sphere.toml"
    cfg.write_text(config_text(rho, kind))
    assert main(["predict", str(cfg), "--fidelity", "bounce", "--json", *options]) == 0
    return json.loads(capsys.readouterr().out)["targets"][0]


@pytest.mark.parametrize("name", list(SPHERES))
@pytest.mark.parametrize("options", [(), ("--tolerance", "0.02")], ids=["default", "tol"])
def test_rig_predict_meets_the_exact_answer(tmp_path, capsys, name, options):
    """`rig predict --fidelity bounce` on each sphere: within 3× its lux_err of the exact
    value; with --tolerance 0.02 within 2 % too. (Before: 219 ± 0.0 lx for 250 lx, 152 lx
    for 500 lx, 46 % low with a 3 % error bar.)"""
    rho, kind = SPHERES[name]
    exact = exact_lux(rho, kind) * area_ratio(sphere_mesh(rho))
    t = predict_json(tmp_path, capsys, rho, kind, *options)
    err = abs(t["lux"] - exact)
    assert t["lux_err"] == pytest.approx(t["lux_err_stat"] + t["lux_err_truncation"],
                                         rel=2e-3, abs=1e-3)
    assert err <= 3.0 * t["lux_err"], (t, exact)
    if options:
        assert err <= 0.02 * exact, (t, exact)
    # the error bar is a useful one, and nothing much is left ungathered by default
    assert t["lux_err"] <= 0.05 * exact
    assert t["lux_err_truncation"] <= 0.01 * t["lux"]


@pytest.mark.parametrize("name", list(SPHERES))
@pytest.mark.parametrize("k", [3, 30])
def test_asked_bounces_show_their_truncation_in_the_error_bar(tmp_path, capsys, name, k):
    """--bounces k: the value is the k-bounce sum and lux_err_truncation bounds the rest —
    in the sphere it *is* the rest (T_k+1/(1 − q) with q = ρ per channel), so it is checked
    against the exact remainder (the saturated set is still 4 % short after 30 bounces)."""
    rho, kind = SPHERES[name]
    scale = area_ratio(sphere_mesh(rho))
    exact = exact_lux(rho, kind) * scale
    # 1024 paths: the bound comes from bounce k + 1's light, itself sampled
    t = predict_json(tmp_path, capsys, rho, kind, "--bounces", str(k), "--samples", "256")
    gathered = exact_lux(rho, kind, last=k) * scale
    remainder = exact - gathered
    assert t["lux"] == pytest.approx(gathered, rel=0.01, abs=3 * t["lux_err_stat"])
    assert t["lux_err_truncation"] == pytest.approx(remainder, rel=0.1, abs=0.003 * exact)
    assert abs(t["lux"] - exact) <= 3.0 * t["lux_err"]
    # (the JSON gives lux_err and its parts to 3 significant figures)
    assert exact <= t["lux"] + 1.005 * t["lux_err_truncation"] + 3.0 * t["lux_err_stat"]


def test_the_chooser_bounds_bounce_light_per_channel():
    """A target 0.7 m from the bulb in the saturated sphere gets 2000 lx direct and 500 lx
    by bounce. Bounded on ρ·LUMA = 0.27, a pilot's two bounces extrapolate to ~150 lx, below
    10 % of the direct light, and the bounce was skipped (20 % low); per channel the red
    light's 1/(1 − 0.9) shows that it is needed."""
    rho, d = (0.9, 0.1, 0.1), 1.0 / np.sqrt(2.0)
    target = Target("facing", (0.0, 0.0, d), (0.0, 0.0, -1.0))
    sc = Scene((lamp_of("bulb"),), (target,))
    p = predict_at_fidelity(sc, sphere_mesh(rho), "bounce", tolerance=0.1)
    exact = I0 / d**2 + exact_lux(rho, "bulb")
    assert p.choices["used"] == "bounce"
    assert abs(p.lux[0] - exact) <= 0.1 * exact
    assert abs(p.lux[0] - exact) <= 3.0 * p.lux_err[0]


#: coverage cases: sphere, options (few paths, so that the statistical part matters)
COVERAGE = (
    ("grey-0.7-disc", dict(bounce_samples=16)),
    ("grey-0.7-disc", dict(bounce_samples=64, bounces=6)),
    ("saturated", dict(bounce_samples=32)),
    ("saturated", dict(bounce_samples=32, bounces=3)),
    ("grey-0.5", dict(bounce_samples=16)),
)


def coverage(name: str, options: dict, seeds: range, n: int = 100) -> tuple[int, int]:
    """(how many receivers have the exact value within 2 lux_err, how many receivers)."""
    rho, kind = SPHERES[name]
    mesh = sphere_mesh(rho, 4)
    exact = exact_lux(rho, kind) * area_ratio(mesh)
    inside = total = 0
    for seed in seeds:
        sc = Scene((lamp_of(kind),), receivers(kind, n, np.random.default_rng(seed)))
        p = predict_at_fidelity(sc, mesh, "bounce", seed=seed, **options)
        assert np.all(p.lux_err > 0) and np.all(np.isfinite(p.lux_err))
        inside += int(np.sum(np.abs(p.lux - exact) <= 2.0 * p.lux_err))
        total += len(p.lux)
    return inside, total


def test_error_bar_coverage_over_many_seeds():
    """The exact value lies within 2× lux_err at least 95 % of the time: 1000 receivers over
    grey and saturated spheres, unbiased or truncated (each case at least 90 %)."""
    inside = total = 0
    for name, options in COVERAGE:
        k, n = coverage(name, options, range(2))
        assert k >= 0.9 * n, (name, options, f"{k}/{n}")
        inside, total = inside + k, total + n
    assert inside >= 0.95 * total, f"{inside}/{total} within 2 lux_err"


def test_zero_bounces_says_its_error_bar_leaves_the_bounce_light_out():
    rho, kind = SPHERES["grey-0.5"]
    sc = Scene((lamp_of(kind),), receivers(kind, 2, np.random.default_rng(0)))
    p = predict_at_fidelity(sc, sphere_mesh(rho, 3), "bounce", bounces=0)
    assert np.all(p.lux == 0.0) and np.all(p.lux_err == 0.0)
    assert any("lux_err does not bound it" in line for line in p.explanation)
