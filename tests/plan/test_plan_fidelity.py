"""The planner at the shadows and soft levels: hand-derived point-lamp numbers through a box
that blocks one lamp and a blue gel in front of another, and the shipped studio set end to end.

E = I cos θ / d² [lx] for an isotropic lamp (concentration 0), written out in each test.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import twin.geometry as g
from rig.cli import main
from twin.plan import Brief, LampFreedom, LuxWish, plan
from twin.plan.matrix import lamp_columns, with_visibility
from twin.plan.rows import make_probes
from twin.scene import DimmerCurve, Lamp, Scene, Target

ROOT = Path(__file__).resolve().parents[2]
STUDIO_SET = ROOT / "configs" / "studio-set.toml"
#: Rec.709 luminance weights of R, G, B, written out (not imported from the code)
REC709 = np.array([0.2126, 0.7152, 0.0722])
LINEAR = DimmerCurve(kind="linear")


def lamp(name: str, pos, cd: float, color=(1.0, 1.0, 1.0), radius: float = 0.0) -> Lamp:
    return Lamp(name=name, position=pos, aim=(0.0, 0.0, -1.0), intensity_cd=cd,
                concentration=0.0, color=color, dimmer=LINEAR, level=0.5, radius_m=radius)


def free(*names: str) -> tuple[LampFreedom, ...]:
    return tuple(LampFreedom(n, level_step=0.0) for n in names)  # continuous dimmers


# lamp A straight above the target, B off to the side; a box on A's line only
A_POS, B_POS = (0.0, 0.0, 3.0), (3.0, 0.0, 4.0)
E_A = 1000.0 * 1.0 / 3.0**2  # I = 1000 cd, d = 3 m, cos θ = 1: 111.1 lx per unit output
E_B = 2000.0 * (4.0 / 5.0) / 5.0**2  # I = 2000 cd, d = 5 m, cos θ = 4/5: 64 lx
# B's line at z = 1.5 is at x = 1.125: far outside the box's |x| ≤ 0.25
BOX = g.transformed(g.box((0.5, 0.5, 0.2)), g.transform_matrix((0.0, 0.0, 1.5)))


def two_lamps() -> tuple[Scene, Brief]:
    scene = Scene((lamp("A", A_POS, 1000.0), lamp("B", B_POS, 2000.0)),
                  (Target("T", (0.0, 0.0, 0.0)),))
    return scene, Brief(wishes=(LuxWish("T", 40.0),), lamps=free("A", "B"))


def test_box_on_a_line_plans_with_b_only_at_shadows():
    scene, brief = two_lamps()
    direct = plan(scene, brief, BOX, "direct")
    # least total output: the brighter lamp per unit output (A, 111.1 lx) alone
    assert direct.outputs == pytest.approx([40.0 / E_A, 0.0], abs=1e-9)
    shadows = plan(scene, brief, BOX, "shadows")
    assert shadows.success and shadows.fidelity == "shadows"
    assert shadows.outputs[1] == pytest.approx(40.0 / E_B, rel=1e-9)  # 0.625
    assert shadows.outputs[0] == pytest.approx(0.0, abs=1e-9)  # A is useless behind the box
    assert shadows.settings["B"].level == pytest.approx(40.0 / E_B, rel=1e-9)
    assert shadows.prediction.fidelity == "shadows"
    assert shadows.prediction.lux[0] == pytest.approx(40.0, rel=1e-9)
    soft = plan(scene, brief, BOX, "soft")  # radius-0 lamps: one ray, as shadows
    assert soft.outputs == pytest.approx(shadows.outputs, abs=1e-12)


def test_blue_gel_scales_the_column_by_its_luminous_transmittance():
    color = (1.0, 0.8, 0.6)
    # unit-luminance tint: rgb = color / (0.2126·1 + 0.7152·0.8 + 0.0722·0.6) = color / 0.82808
    rgb = np.array(color) / (0.2126 * 1.0 + 0.7152 * 0.8 + 0.0722 * 0.6)
    factor = 0.0722 * 0.8 * 0.6 / 0.82808  # luminance of the blue that passes, by hand
    gel = g.transformed(g.quad((1.0, 1.0), g.SurfaceMaterial(reflectance=(0.0, 0.0, 0.1),
                                                             transmittance=(0.0, 0.0, 0.8))),
                        g.transform_matrix((0.0, 0.0, 2.0)))
    scene = Scene((lamp("A", A_POS, 1000.0, color=color),), (Target("T", (0.0, 0.0, 0.0)),))
    brief = Brief(wishes=(LuxWish("T", 3.0),), lamps=free("A"))
    probes = make_probes(scene, brief)
    col_direct = lamp_columns([scene.lamps[0]], probes)[:, 0]
    assert col_direct[0] == pytest.approx(E_A, rel=1e-12)
    for level in ("shadows", "soft"):
        pr = with_visibility(probes, scene, gel, level)
        col = lamp_columns([scene.lamps[0]], pr)[:, 0]
        assert col[0] == pytest.approx(E_A * factor, rel=1e-9)
    d, s = plan(scene, brief, gel, "direct"), plan(scene, brief, gel, "shadows")
    assert d.outputs[0] == pytest.approx(3.0 / E_A, rel=1e-9)
    # what the planner commands (a continuous linear dimmer: level = output), by hand
    assert d.settings["A"].level == pytest.approx(3.0 / E_A, rel=1e-9)  # 0.027
    assert s.settings["A"].level == pytest.approx(3.0 / (E_A * factor), rel=1e-9)  # 0.6457
    assert s.outputs[0] == pytest.approx(s.settings["A"].level, rel=1e-12)
    assert s.prediction.lux[0] == pytest.approx(3.0, rel=1e-9)
    # only blue passes: the target's light is (0, 0, 0.8 · rgb_b · E_A · o)
    assert s.prediction.rgb[0] == pytest.approx([0.0, 0.0, 0.8 * rgb[2] * E_A * s.outputs[0]],
                                                rel=1e-9, abs=1e-12)


def test_cylindrical_probe_is_shadowed_from_its_point():
    # a face at (-1, 0, 1.5); a box half way to A on that line; B's line passes at x = 0.2
    box = g.transformed(g.box((0.2, 0.2, 0.2)), g.transform_matrix((-0.5, 0.0, 2.25)))
    scene = Scene((lamp("A", A_POS, 1000.0), lamp("B", B_POS, 2000.0)),
                  (Target("F", (-1.0, 0.0, 1.5)),))
    brief = Brief(wishes=(LuxWish("F", 10.0, measure="cylindrical"),), lamps=free("A", "B"))
    pr = with_visibility(make_probes(scene, brief), scene, box, "shadows")
    assert pr.visibility.tolist() == [[0.0, 1.0]]
    # the vertical illuminance facing a lamp horizontally is I (h/d) / d² (h the horizontal
    # distance), the cylindrical mean that over π: A (h = 1, d² = 3.25), B (h = 4, d² = 22.25)
    e_a = 1000.0 * (1.0 / np.sqrt(3.25)) / 3.25 / np.pi  # 54.3 lx
    e_b = 2000.0 * (4.0 / np.sqrt(22.25)) / 22.25 / np.pi  # 24.3 lx
    direct = plan(scene, brief, box, "direct")
    assert direct.outputs == pytest.approx([10.0 / e_a, 0.0], rel=1e-9, abs=1e-9)
    res = plan(scene, brief, box, "shadows")
    assert res.outputs == pytest.approx([0.0, 10.0 / e_b], rel=1e-9, abs=1e-9)
    assert res.wishes[0].predicted == pytest.approx(10.0, rel=1e-9)


def test_soft_plans_are_reproducible_and_bounce_plans_at_soft():
    scene = Scene((lamp("A", A_POS, 1000.0, radius=0.4), lamp("B", B_POS, 2000.0)),
                  (Target("T", (0.0, 0.0, 0.0)),))
    # a small box: a penumbra of the 0.4 m disc at the target, not an umbra
    box = g.transformed(g.box((0.2, 0.2, 0.05)), g.transform_matrix((0.1, 0.0, 1.5)))
    brief = Brief(wishes=(LuxWish("T", 40.0),), lamps=free("A", "B"))
    a, b = plan(scene, brief, box, "soft"), plan(scene, brief, box, "soft")
    assert a.settings == b.settings
    v = with_visibility(make_probes(scene, brief), scene, box, "soft").visibility
    assert 0.0 < v[0, 0] < 1.0 and v[0, 1] == 1.0  # A partly hidden, B fully seen
    c = plan(scene, brief, box, "bounce")
    assert c.fidelity == "soft" and c.prediction.fidelity == "soft"
    assert "not bounce" in c.message
    assert c.settings == a.settings


def test_columns_refuse_a_level_the_probes_were_not_prepared_for():
    scene, brief = two_lamps()
    probes = make_probes(scene, brief)
    with pytest.raises(ValueError, match="shadows"):
        lamp_columns([scene.lamps[0]], probes, "shadows")
    with pytest.raises(ValueError, match="bounce"):
        lamp_columns([scene.lamps[0]], probes, "bounce")


def test_studio_set_plan_at_shadows_is_what_predict_says(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["plan", str(STUDIO_SET), "--fidelity", "shadows", "--json",
                 "--out", str(out)]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert planned["fidelity"] == "shadows"
    assert main(["predict", str(STUDIO_SET), "--settings", str(out), "--fidelity", "shadows",
                 "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    lux = {t["name"]: t["lux"] for t in got["targets"]}
    for t in planned["targets"]:
        assert t["lux"] == pytest.approx(lux[t["name"]], rel=0.005)
    desk = next(t for t in planned["targets"] if t["name"] == "desk")
    assert desk["wishes"][0]["predicted"] == pytest.approx(lux["desk"], rel=0.005)
    # the gap this closes: the direct plan's desk, predicted at shadows, is far below its
    # planned value (the presenter's shadow)
    d_out = tmp_path / "d.json"
    assert main(["plan", str(STUDIO_SET), "--fidelity", "direct", "--json",
                 "--out", str(d_out)]) == 0
    d_desk = next(t for t in json.loads(capsys.readouterr().out)["targets"]
                  if t["name"] == "desk")["lux"]
    assert main(["predict", str(STUDIO_SET), "--settings", str(d_out), "--fidelity",
                 "shadows", "--json"]) == 0
    d_shadow = next(t for t in json.loads(capsys.readouterr().out)["targets"]
                    if t["name"] == "desk")["lux"]
    assert d_shadow < 0.8 * d_desk
    assert abs(lux["desk"] - 500.0) < abs(d_shadow - 500.0)  # planning with shadows helps


def test_knob_search_sees_the_shadow_in_columns_and_derivatives():
    """Cone search at shadows: the matrix and its knob derivatives are the direct ones with
    the rows of shadowed probes zeroed. A thin box (|x − 0.4| ≤ 0.2, 1.45 ≤ z ≤ 1.55) under a
    lamp at (0, 0, 3) hides floor points whose line x(z) = x_p (1 − z/3) enters it:
    0.4833 x_p ≤ 0.6 and 0.5167 x_p ≥ 0.2, i.e. 0.387 ≤ x_p ≤ 1.241."""
    import math

    from twin.plan.search import Problem

    xs = (-1.0, -0.5, 0.0, 0.3, 0.8, 1.0, 1.4)
    hidden = np.array([0.387 <= x <= 1.241 for x in xs])
    assert hidden.tolist() == [False, False, False, False, True, True, False]
    box = g.transformed(g.box((0.4, 0.4, 0.1)), g.transform_matrix((0.4, 0.0, 1.5)))
    spot = Lamp(name="spot", position=A_POS, aim=(0.0, 0.0, -1.0), intensity_cd=5000.0,
                concentration=2.0, cone=math.radians(20.0), dimmer=LINEAR)
    targets = tuple(Target(f"p{i}", (x, 0.0, 0.0)) for i, x in enumerate(xs))
    brief = Brief(wishes=tuple(LuxWish(t.name, 100.0) for t in targets),
                  lamps=(LampFreedom("spot", cone=(0.1, 0.8)),))
    scene = Scene((spot,), targets)
    th, soft = np.array([math.radians(22.0)]), math.radians(6.0)
    a_d, da_d = Problem(scene, brief).matrix(th, soft, grad=True)
    a_s, da_s = Problem(scene, brief, box, "shadows").matrix(th, soft, grad=True)
    keep = np.where(hidden, 0.0, 1.0)[:, None]
    assert np.count_nonzero(da_d[hidden]) > 0  # the cone's edge does reach the hidden probes
    np.testing.assert_allclose(a_s, a_d * keep, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(da_s, da_d * keep, rtol=1e-12, atol=0.0)


def test_visibility_is_kept_for_a_re_plan_and_recast_when_a_lamp_moves(monkeypatch):
    """A re-plan of the same rig casts no rays again (and gives the same plan); moving a
    lamp, or planning at another level, casts them afresh (and the box is still seen)."""
    import twin.plan.matrix as matrix
    from twin.setcache import forget

    forget()
    calls = []
    real = matrix.probe_visibility

    def counted(*a, **k):
        calls.append(a[3])
        return real(*a, **k)

    monkeypatch.setattr(matrix, "probe_visibility", counted)
    scene, brief = two_lamps()
    first = plan(scene, brief, BOX, "shadows")
    again = plan(scene, brief, BOX, "shadows")
    assert calls == ["shadows"]
    assert again.settings == first.settings
    assert first.outputs[0] == pytest.approx(0.0, abs=1e-9)  # A behind the box, as above
    moved = Scene((lamp("A", (0.0, 0.0, 3.0), 1000.0), lamp("B", (3.0, 0.5, 4.0), 2000.0)),
                  scene.targets)
    plan(moved, brief, BOX, "shadows")
    plan(scene, brief, BOX, "soft")
    assert calls == ["shadows", "shadows", "soft"]
