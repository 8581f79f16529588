"""photometry_model = "auto" picks the Warn surrogate only where it meets the tolerance at
every target; rig fixture reports the surrogate's errors; the planner plans table lamps."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import rig
from rig.cli import main
from tests.photometry.synth import write_ies
from twin.photometry import read_photometry
from twin.photometry.surrogate import fit_surrogate

DATA = Path(__file__).parent / "data"


def _config(tmp_path, file: Path, model: str, tolerance: float | None, lux=None) -> Path:
    if file.parent != tmp_path:
        shutil.copy(file, tmp_path / file.name)
    tol = "" if tolerance is None else f"[scene]\ntolerance = {tolerance}\n"
    body = (f'{tol}[[lamps]]\nname = "spot"\nposition = [0, 0, 4]\naim = [0, 0, -1]\n'
            f'photometry = "{file.name}"\nphotometry_model = "{model}"\n')
    for i, x in enumerate(np.linspace(-1.5, 1.5, 7)):
        wish = "" if lux is None else f"lux = {lux}\n"
        body += f'[[targets]]\nname = "t{i}"\nposition = [{x:.3f}, 0.2, 0]\n{wish}'
    cfg = tmp_path / "rig.toml"
    cfg.write_text(body)
    return cfg


def _lux(cfg: Path, model: str | None = None) -> tuple[np.ndarray, tuple[str, ...]]:
    c = rig.load(cfg)
    if model is not None:
        from dataclasses import replace
        c.scene = replace(c.scene, lamps=tuple(replace(lp, photometry_model=model)
                                                for lp in c.scene.lamps))
    p = rig.predict(c, explain=True)
    return np.array(list(p.lux.values())), p.explanation


def _cos_file(tmp_path) -> Path:
    v = np.arange(0.0, 90.01, 0.5)
    return write_ies(tmp_path / "src-cos.ies", np.array([0.0]), v,
                     (4000.0 * np.cos(np.radians(v)) ** 6)[None, :])


def test_auto_picks_warn_where_the_surrogate_is_good_enough(tmp_path):
    cfg = _config(tmp_path, _cos_file(tmp_path), "auto", 0.01)
    lux, why = _lux(cfg)
    table, _ = _lux(cfg, "table")
    assert "lamp 'spot': warn model" in why[0]
    assert np.all(np.abs(lux - table) <= 0.01 * table)  # the chosen model within tolerance
    assert not np.allclose(lux, table, rtol=1e-12)  # and it really is another model


def test_auto_picks_the_table_where_the_surrogate_misses(tmp_path, capsys):
    cfg = _config(tmp_path, DATA / "bega-50988.ies", "auto", 0.01)
    lux, why = _lux(cfg)
    table, _ = _lux(cfg, "table")
    warn, _ = _lux(cfg, "warn")
    assert "lamp 'spot': table model" in why[0] and "more than the tolerance" in why[0]
    np.testing.assert_allclose(lux, table, rtol=1e-12)
    assert np.max(np.abs(warn - table) / table) > 0.01  # the surrogate would have missed
    # a loose --tolerance makes the same config pick the surrogate, and says so
    assert main(["predict", str(cfg), "--tolerance", "0.5", "--explain"]) == 0
    assert "lamp 'spot': warn model" in capsys.readouterr().out


def test_fixture_reports_the_surrogate(tmp_path, capsys):
    f = _cos_file(tmp_path)
    png = tmp_path / "polar.png"
    assert main(["fixture", str(f), "--json", "--plot", str(png)]) == 0
    d = json.loads(capsys.readouterr().out)
    s = d["surrogate"]
    # a cos^6 file: the surrogate is the file itself
    assert s["concentration"] == pytest.approx(6.0, rel=0.01)
    assert s["i0_cd"] == pytest.approx(4000.0, rel=0.005)
    assert s["rms_error_pct"] < 0.2 and abs(s["flux_error_pct"]) < 0.5
    beam = 2 * math.degrees(math.acos(0.5 ** (1 / 6)))  # the closed form beam angle
    assert d["beam_deg"]["C0-C180"] == pytest.approx(beam, abs=0.11)
    assert s["beam_deg"] == pytest.approx(beam, abs=0.2)
    assert d["flux_lm"] == pytest.approx(2 * math.pi * 4000.0 / 7, rel=0.005)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_fixture_on_a_real_downlight_reports_what_the_issue_describes():
    t = read_photometry(DATA / "bega-50988.ies")
    s = fit_surrogate(t)
    # the file's beam is 32.5°; a cos^c lobe cannot hold it (RMS and max error of several %)
    assert s.rms_pct > 2 and s.max_pct > 5 and abs(s.beam_deg - 32.5) > 2


def test_the_planner_plans_a_table_lamp(tmp_path):
    cfg = _config(tmp_path, DATA / "bega-50988.ies", "table", None, lux=60.0)
    r = rig.plan(rig.load(cfg))
    level = r.settings["spot"].level
    assert 0.0 < level < 1.0
    # the plan's predicted lux is the table's at that level
    full, _ = _lux(cfg)
    assert np.mean(full * level) == pytest.approx(np.mean([60.0] * 7), rel=0.3)


def test_explain_names_each_lamps_model(tmp_path, capsys):
    """The direct level's line says which lamps use their table, their Warn surrogate or a
    Warn lobe (it said "Warn model" for every lamp): predict, and the renderer's line."""
    shutil.copy(DATA / "bega-50988.ies", tmp_path / "bega.ies")
    cos = _cos_file(tmp_path)
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        '[[lamps]]\nname = "down"\nposition = [0, 0, 4]\naim = [0, 0, -1]\n'
        'photometry = "bega.ies"\n'
        f'[[lamps]]\nname = "soft"\nposition = [1, 0, 4]\naim = [0, 0, -1]\n'
        f'photometry = "{cos.name}"\nphotometry_model = "warn"\n'
        '[[lamps]]\nname = "fill"\nposition = [-1, 0, 4]\naim = [0, 0, -1]\n'
        'intensity_cd = 900.0\nconcentration = 2.0\n'
        '[[targets]]\nname = "t"\nposition = [0, 0, 0]\n')
    want = "lamp models: table for 'down'; Warn surrogate for 'soft'; Warn for 'fill'"
    assert main(["predict", str(cfg), "--explain", "--fidelity", "direct"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("direct:")]
    assert lines == [f"direct: no occlusion; {want}; ambient a constant"]
    from twin.geometry import empty
    from twin.render import Camera, RenderOptions, render

    c = rig.load(cfg)
    scene, _ = rig.api.lamp_models(c, c.scene, None)
    cam = Camera("c", (0.0, -3.0, 1.0), (0.0, 0.0, 0.0), width=4, height=3)
    res = render(scene, empty(), cam, RenderOptions(level="direct"))
    assert f"direct: no occlusion (no shadow rays); {want}" in res.explanation


def test_a_plane_that_never_reaches_half_the_peak_has_no_beam(tmp_path, capsys):
    """An asymmetric fixture (a cyc light): its peak, 1000 cd, lies 40° out in C0; C90 and
    C180 (and C270 by bilateral symmetry) reach 300 cd only. The C90–C270 plane has no beam
    (nowhere 50 % of the peak): `rig fixture` said "beam 0.0 deg". By hand, with
    I = I_p exp(−((γ − 40°)/s)²): the outer γ at level L is 40° + s √ln(I_p/L), so the C0
    half's 50 % is 40 + 15 √ln 2 = 52.49°, its 10 % 40 + 15 √ln 10 = 62.76°, and a 300 cd
    half's 100 cd is 40 + 20 √ln 3 = 60.96°."""
    v = np.arange(0.0, 90.01, 1.0)
    c0 = 1000.0 * np.exp(-(((v - 40.0) / 15.0) ** 2))
    side = 300.0 * np.exp(-(((v - 40.0) / 20.0) ** 2))
    c0[0] = side[0]  # one nadir for every plane
    f = write_ies(tmp_path / "cyc.ies", np.array([0.0, 90.0, 180.0]), v,
                  np.array([c0, side, side]))
    assert main(["fixture", str(f), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["beam_deg"]["C90-C270"] is None
    assert d["field_deg"]["C90-C270"] == pytest.approx(2 * (40 + 20 * math.log(3) ** 0.5),
                                                       abs=0.2)
    assert d["beam_deg"]["C0-C180"] == pytest.approx(40 + 15 * math.log(2) ** 0.5, abs=0.2)
    assert d["field_deg"]["C0-C180"] == pytest.approx(
        40 + 15 * math.log(10) ** 0.5 + 40 + 20 * math.log(3) ** 0.5, abs=0.2)
    assert main(["fixture", str(f)]) == 0
    text = capsys.readouterr().out
    assert "C90-C270: beam none, field 121.9 deg" in text, text
