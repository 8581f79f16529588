"""Found by trying the product as a new user (session 5): each test failed on the code
before its fix. Files and options a careless user gets wrong must be refused in one line
naming the file and the key, never silently taken for something else."""

from __future__ import annotations

import json

import pytest

from rig.cli import main
from rig.errors import ConfigError

RIG = """
[[lamps]]
name = "key"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 900.0
concentration = 0.0

[[targets]]
name = "below"
position = [0.0, 0.0, 0.0]
lux = 50.0
"""

PATCHED = """
[rig]
[[rig.lamps]]
lamp = "key"
bus = "dmx:/dev/null"
dmx = 1
"""


@pytest.fixture
def cfg(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(RIG)
    return path


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rig: error: ") and "Traceback" not in err
    return err


@pytest.mark.parametrize("version", [2, "1", True])
def test_a_settings_file_of_another_version_is_refused(cfg, tmp_path, capsys, version):
    """A settings file says its version; one this code does not read was taken as version 1."""
    s = tmp_path / "s.json"
    s.write_text(json.dumps({"version": version, "lamps": {"key": {"level": 0.5}}}))
    assert main(["predict", str(cfg), "--settings", str(s)]) == 2
    err = one_line_error(capsys)
    assert "s.json" in err and "key 'version'" in err


def test_a_settings_file_without_a_version_is_version_1(cfg, tmp_path, capsys):
    s = tmp_path / "s.json"
    s.write_text(json.dumps({"lamps": {"key": {"level": 0.5}}}))
    assert main(["predict", str(cfg), "--settings", str(s), "--json"]) == 0
    # one bare bulb 3 m above: E = I/h² = 900/9 = 100 lx at full, 50 lx at half
    assert json.loads(capsys.readouterr().out)["targets"][0]["lux"] == pytest.approx(50.0)


def test_a_cue_file_of_another_version_is_refused_not_rewritten(cfg, tmp_path):
    """The console rewrites its cue file (as version 1) on every change: a newer file was
    read as version 1 and would have been overwritten."""
    from rig.config import load_config
    from rig.console.cues import CueStore

    f = tmp_path / "rig.cues.json"
    text = json.dumps({"version": 2, "cues": [{"id": "1", "lamps": {"key": {"level": 1}}}]})
    f.write_text(text)
    with pytest.raises(ConfigError, match=r"rig\.cues\.json: key 'version'"):
        CueStore(f, load_config(str(cfg)).scene)
    assert f.read_text() == text


GRID = """
[[grids]]
name = "floor"
rectangle = { corner = [-2.0, -1.0, 0.0], u = [4.0, 0.0, 0.0], v = [0.0, 2.0, 0.0] }
spacing = 1.0
"""


def test_map_spacing_replaces_the_grids_own(cfg, capsys):
    """`rig map --surface GRID --spacing M` was silently ignored for a [[grids]] entry."""
    cfg.write_text(RIG + GRID)
    assert main(["map", str(cfg), "--surface", "floor", "--spacing", "0.5", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["spacing_m"] == [0.5, 0.5] and got["stats"]["n"] == 8 * 4
    pts = [tuple(p) for p in got["points"]]
    assert pts[0] == pytest.approx((-1.75, -0.75, 0.0))  # the first cell's centre
    for (x, y, _), e in zip(pts, got["lux"], strict=True):  # a bare bulb: I h / (h² + r²)^1.5
        assert e == pytest.approx(900.0 * 3.0 / (9.0 + x * x + y * y) ** 1.5, rel=1e-6)


def test_map_spacing_too_fine_names_the_option(cfg, capsys):
    cfg.write_text(RIG + GRID)
    assert main(["map", str(cfg), "--surface", "floor", "--spacing", "0.001", "--json"]) == 2
    err = one_line_error(capsys)
    assert "rig.toml" in err and "key '--spacing'" in err and "at most 2000" in err


PENUMBRA = """
[scene]
samples = 64

[[scene.meshes]]
name = "card"                  # an opaque card at 1 m whose edge runs under the disc lamp
primitive = "quad"
size = [2.0, 2.0]
rotate_deg = [0.0, 0.0, 17.0]
translate = [1.03, 0.0, 1.0]

[[lamps]]
name = "disc"
position = [0.0, 0.0, 2.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
radius_m = 0.3

[[targets]]
name = "edge"
position = [0.0, 0.0, 0.0]
lux = 100.0
"""


def test_plan_table_shows_lux_err_where_the_plan_is_sampled(cfg, tmp_path, capsys):
    """`rig plan --fidelity soft` printed sampled predictions without their error bar
    (the JSON had lux_err, the table and the report did not)."""
    cfg.write_text(PENUMBRA)
    assert main(["plan", str(cfg), "--fidelity", "soft", "--json"]) == 0
    target = json.loads(capsys.readouterr().out)["targets"][0]
    assert target["lux_err"] > 0.1  # the target sits in the card's penumbra
    report = tmp_path / "r.html"
    assert main(["plan", str(cfg), "--fidelity", "soft", "--report", str(report)]) == 0
    out = capsys.readouterr().out
    head, row = [ln for ln in out.splitlines() if ln.startswith(("target ", "edge "))]
    assert head.split()[:5] == ["target", "wish", "predicted", "±", "lux"]
    assert float(row.split()[4]) == pytest.approx(target["lux_err"], abs=0.051)
    assert "<th>± lux</th>" in report.read_text()
    # unsampled, no column
    assert main(["plan", str(cfg), "--fidelity", "shadows"]) == 0
    assert "± lux" not in capsys.readouterr().out


def test_a_yoke_zero_along_its_axis_is_refused(cfg, capsys):
    """`yoke = {axis, zero}` with zero along the axis gives pan no zero; the zero was
    silently replaced by an arbitrary direction across the axis (pan then turned the beam
    somewhere the user never said)."""
    from pathlib import Path

    profile = Path(__file__).resolve().parents[2] / "configs/fixtures/ofl"
    patch = f"""
[rig]
[[rig.lamps]]
lamp = "key"
bus = "sacn:127.0.0.1?universe=1"
dmx = 1
fixture = "{profile / 'robe-robin-ledwash-600.json'}"
mode = "3rd"
yoke = {{ axis = [0.0, 0.0, -1.0], zero = [0.0, 0.0, 2.0] }}
"""
    cfg.write_text(RIG + patch)
    assert main(["apply", "--recover", "--config", str(cfg), "--backend", "sim"]) == 2
    err = one_line_error(capsys)
    assert "rig.toml" in err and "lamp 'key'" in err and "key 'zero'" in err


def test_ctrl_c_while_planning_says_nothing_was_sent(tmp_path, capsys, monkeypatch):
    """`rig run` interrupted while planning said only "rig: interrupted": the technician
    could not tell whether anything had gone to the rig."""
    from rig import api
    from rig.devices.sim import reset_sim
    from rig.interrupts import Interrupted

    cfg = tmp_path / "rig.toml"
    cfg.write_text(RIG + PATCHED)

    def interrupted(*_a, **_k):
        raise Interrupted("", 15)  # SIGTERM arriving inside the planner

    reset_sim()
    monkeypatch.setattr(api, "plan", interrupted)
    assert main(["run", str(cfg)]) == 143
    err = capsys.readouterr().err
    assert "interrupted while planning; nothing was sent" in err and "Traceback" not in err


def test_a_bad_bus_option_reads_as_english(cfg, tmp_path, capsys):
    cfg.write_text(RIG + PATCHED)
    s = tmp_path / "s.json"
    s.write_text(json.dumps({"lamps": {"key": {"level": 0.5}}}))
    assert main(["apply", str(s), "--config", str(cfg), "--backend",
                 "modbus-rtu:/dev/null?baud=fast"]) == 2
    assert "option 'baud' must be an integer, got 'fast'" in one_line_error(capsys)  # "a int"


def test_a_truncated_photometric_file_reads_as_english(tmp_path, capsys):
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "configs/fixtures/fresnel-2k.ies"
    f = tmp_path / "cut.ies"
    f.write_text("\n".join(src.read_text().splitlines()[:14]) + "\n")
    assert main(["fixture", str(f)]) == 2
    # was "the vertical angles needs 91 numbers, found 60"
    assert "truncated: the vertical angles: 91 numbers needed, 60 found" in one_line_error(capsys)


def test_map_says_every_file_it_wrote(cfg, tmp_path, capsys):
    """`rig map --csv F` wrote F and said nothing of it ("; wrote X" named only --out)."""
    cfg.write_text(RIG + GRID)
    csv, png = tmp_path / "f.csv", tmp_path / "f.png"
    assert main(["map", str(cfg), "--surface", "floor", "--csv", str(csv)]) == 0
    assert capsys.readouterr().out.rstrip().endswith(f"; wrote {csv}") and csv.is_file()
    assert main(["map", str(cfg), "--surface", "floor", "--csv", str(csv), "--out", str(png)]) == 0
    assert capsys.readouterr().out.rstrip().endswith(f"; wrote {png}, {csv}")


@pytest.mark.parametrize("bias", ["-1", "1.5", "nan"])
def test_a_sensor_bias_outside_0_1_is_refused(bias, capsys):
    """`--sensor-bias -1` was taken: the simulated sensors' calibration factors 1 + b·N(0, 1)
    then read the truth upside down (38 of 56 readings left out as outliers)."""
    from pathlib import Path

    configs = Path(__file__).resolve().parents[2] / "configs"
    assert main(["run", str(configs / "studio.toml"), "--truth",
                 str(configs / "studio-truth.toml"), "--closed-loop",
                 f"--sensor-bias={bias}"]) == 2
    assert "key '--sensor-bias': must lie in [0, 1)" in one_line_error(capsys)
