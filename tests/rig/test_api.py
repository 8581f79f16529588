"""The front door (rig.load, predict, plan, render, grid_map; twin.illuminance, predict):
each result's ``as_dict()`` is the object the CLI's ``--json`` prints, files written by
``save`` are the CLI's, options are keyword-only, errors are the CLI's one line, and the
twin's functions give hand-derived values."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

import rig
import twin
from rig.cli import main

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def cli_json(capsys, *argv: str) -> dict:
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name, opts, args", [
    ("studio.toml", {}, []),
    ("set-with-flag.toml", {"fidelity": "soft", "samples": 8, "explain": True},
     ["--fidelity", "soft", "--samples", "8", "--explain"]),
    ("set-with-flag.toml", {"tolerance": 0.05}, ["--tolerance", "0.05"]),
])
def test_predict_as_dict_is_the_cli_json(capsys, name, opts, args):
    cfg = rig.load(CONFIGS / name)
    got = rig.predict(cfg, **opts).as_dict()
    want = cli_json(capsys, "predict", str(CONFIGS / name), "--json", *args)
    assert got == want and len(got["targets"]) >= 2


def test_predict_at_settings_from_a_plan_and_from_its_file(tmp_path, capsys):
    cfg = rig.load(CONFIGS / "studio.toml")
    r = rig.plan(cfg)
    assert isinstance(r.settings, rig.Settings) and set(r.settings) == {
        lp.name for lp in cfg.scene.lamps}
    path = tmp_path / "plan.json"
    r.settings.save(path)
    assert main(["plan", str(CONFIGS / "studio.toml"), "--out", str(tmp_path / "cli.json")]) == 0
    capsys.readouterr()
    assert json.loads(path.read_text()) == json.loads((tmp_path / "cli.json").read_text())
    by_object = rig.predict(cfg, settings=r.settings).as_dict()
    assert by_object == rig.predict(cfg, settings=path).as_dict()
    assert by_object == cli_json(capsys, "predict", str(CONFIGS / "studio.toml"), "--json",
                                 "--settings", str(path))
    assert by_object["targets"] == r.prediction.as_dict()["targets"]


@pytest.mark.parametrize("opts, args", [({}, []), ({"tolerance": 0.05}, ["--tolerance", "0.05"])])
def test_plan_as_dict_is_the_cli_json(capsys, opts, args):
    cfg = rig.load(CONFIGS / "set-with-flag.toml")
    got = rig.plan(cfg, **opts).as_dict()
    want = cli_json(capsys, "plan", str(CONFIGS / "set-with-flag.toml"), "--json", *args)
    for d in (got, want):  # the one field that is measured, not computed
        assert d.pop("time_s") >= 0
    assert got == want and got["wishes"]
    assert ("fidelity_choice" in got) == bool(opts)


def test_render_and_map_save_what_the_cli_writes(tmp_path, capsys):
    cfg = rig.load(CONFIGS / "studio-set.toml")
    r = rig.plan(cfg)
    r.settings.save(tmp_path / "plan.json")
    img = rig.render(cfg, camera="main", settings=r.settings, resolution="64x36")
    img.save(tmp_path / "api.png")
    cli = cli_json(capsys, "render", str(CONFIGS / "studio-set.toml"), "--camera", "main",
                   "--settings", str(tmp_path / "plan.json"), "--resolution", "64x36",
                   "--out", str(tmp_path / "cli.png"), "--json")
    a, b = image.imread(tmp_path / "api.png"), image.imread(tmp_path / "cli.png")
    assert a.shape == (36, 64, 4) and a.max() > 0
    np.testing.assert_array_equal(a, b)
    mine = img.as_dict()
    assert cli.pop("out") == str(tmp_path / "cli.png")
    assert abs(cli.pop("seconds") - mine.pop("seconds")) < 60
    assert cli == mine
    m = rig.grid_map(cfg, surface="stage", settings=r.settings)
    m.save_csv(tmp_path / "api.csv")
    cli = cli_json(capsys, "map", str(CONFIGS / "studio-set.toml"), "--surface", "stage",
                   "--settings", str(tmp_path / "plan.json"), "--json",
                   "--csv", str(tmp_path / "cli.csv"))
    assert m.as_dict() == cli and cli["stats"]["n"] == len(m.lux) > 100
    assert (tmp_path / "api.csv").read_text() == (tmp_path / "cli.csv").read_text()
    assert m.stats["e_min"] == pytest.approx(float(np.min(m.lux)))
    assert m.points.shape == (len(m.lux), 3)


def test_options_are_keyword_only_and_errors_are_the_cli_line(tmp_path, capsys):
    cfg = rig.load(CONFIGS / "studio.toml")
    for fn in (rig.predict, rig.plan):
        with pytest.raises(TypeError):
            fn(cfg, None)
    with pytest.raises(rig.ConfigError) as exc:
        rig.predict(cfg, tolerance=2.0)
    assert main(["predict", str(CONFIGS / "studio.toml"), "--tolerance", "2"]) == 2
    assert capsys.readouterr().err.strip() == f"rig: error: {exc.value}"
    missing = tmp_path / "missing.toml"
    with pytest.raises(rig.ConfigError) as exc:
        rig.load(missing)
    assert main(["predict", str(missing)]) == 2
    assert capsys.readouterr().err.strip() == f"rig: error: {exc.value}"
    assert str(missing) in str(exc.value)


def test_typed_accessors():
    cfg = rig.load(CONFIGS / "studio-set.toml")
    assert list(cfg.cameras) == ["main", "overview"] and cfg.cameras["main"].name == "main"
    assert "stage" in cfg.grids and cfg.geometry.mesh.n_faces > 100
    assert cfg.brief.wishes and cfg.patch is None
    studio = rig.load(CONFIGS / "studio.toml")
    assert set(studio.patch.lamps) == {lp.name for lp in studio.scene.lamps}
    assert studio.cameras == {} and studio.grids == {}


def test_twin_illuminance_and_predict_by_hand():
    """A bare bulb (c = 0) of I = 400 cd at h = 2 m: E = I cos θ / d² on the floor; a
    flag between bulb and target blocks it at the shadows level (ambient only)."""
    bulb = twin.Lamp("bulb", (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), 400.0, concentration=0.0)
    x = np.array([0.0, 1.0, 3.0])
    pts = np.column_stack([x, np.zeros(3), np.zeros(3)])
    d = np.hypot(x, 2.0)
    np.testing.assert_allclose(twin.illuminance([bulb], pts, [(0, 0, 1)] * 3),
                               400.0 * (2.0 / d) / d**2, rtol=1e-12)
    np.testing.assert_allclose(twin.illuminance([bulb], pts), 400.0 / d**2, rtol=1e-12)
    floor = twin.Target("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    scene = twin.Scene((bulb,), (floor,), ambient_lux=7.0)
    assert twin.illuminance(scene, [(0.0, 0.0, 0.0)])[0] == pytest.approx(107.0, rel=1e-12)
    assert twin.predict(scene).lux[0] == pytest.approx(107.0, rel=1e-12)
    from twin import geometry as geo
    flag = geo.transformed(geo.quad((0.5, 0.5), geo.SurfaceMaterial(), "flag"),
                           geo.transform_matrix(translate=(0.0, 0.0, 1.0)))  # half way up
    shadowed = twin.predict(scene, flag, fidelity="shadows")
    assert shadowed.lux[0] == pytest.approx(7.0, abs=1e-9)
    assert twin.predict(scene, flag, fidelity="direct").lux[0] == pytest.approx(107.0)
    assert math.isclose(twin.predict(scene, fidelity="direct").lux[0], 107.0)
