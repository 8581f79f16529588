"""rig calibrate --sequence / --readings, calibration files, --calibration on the other
commands, and the one-line errors of bad readings."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from rig.cli import main
from rig.config import load_config
from tests.calibration.truth import ROOT, STUDIO, fill_template, truth_scene

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one sequence in all
pytestmark = pytest.mark.xdist_group("calibration.test_cli")

GAINS = {"key": 0.7, "fill": 1.25, "back": 0.9, "cyc": 0.65}


def rig(*argv: str) -> tuple[int, str, str]:
    p = subprocess.run([sys.executable, "-m", "rig.cli", *argv], capture_output=True,
                       text=True, cwd=ROOT, timeout=120)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    """The studio's sequence (rig calibrate --sequence --out), filled in from a truth with
    other gains and +40 lx of ambient, read with a class B meter (5 % at 1σ)."""
    d = tmp_path_factory.mktemp("cal")
    seq = d / "sequence.json"
    assert main([ "calibrate", str(STUDIO), "--sequence", "--out", str(seq)]) == 0
    cfg = load_config(STUDIO)
    truth = truth_scene(cfg.scene, gains=GAINS, ambient=60.0)
    obj = fill_template(json.loads(seq.read_text()), cfg.scene, truth, 0.05,
                        np.random.default_rng(4))
    r = d / "readings.json"
    r.write_text(json.dumps(obj))
    return d, r


def test_sequence_says_how_many_readings_and_how_long(capsys, tmp_path):
    assert main(["calibrate", str(STUDIO), "--sequence"]) == 0
    out = capsys.readouterr().out
    # dark + 4 lamps x 3 levels + the cue = 14 states; 4 + 4 cue targets, and per lamp
    # 3 x (5 beam places + the targets it lights)
    assert "14 rig states" in out and "min by hand" in out
    obj = json.loads(main(["calibrate", str(STUDIO), "--sequence", "--json"]) or
                     capsys.readouterr().out)
    n = sum(len(r["lux"]) + len(r.get("points", [])) for r in obj["readings"])
    assert f"{n} meter readings" in obj["instructions"]
    assert obj["readings"][0]["settings"]["lamps"]["key"] == {"level": 0.0}


def test_readings_to_calibration_json_and_back(filled, capsys):
    d, readings = filled
    cal = d / "cal.json"
    assert main(["calibrate", str(STUDIO), "--readings", str(readings), "--out", str(cal),
                 "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["success"] and obj["calibration"] == str(cal)
    for key in ("message", "parameters", "residuals", "outliers"):
        assert key in obj
    by = {(p["lamp"], p["name"]): p for p in obj["parameters"]}
    for lamp, g in GAINS.items():
        p = by[(lamp, "gain")]
        assert set(p) >= {"lamp", "name", "value", "std", "nominal"}
        assert abs(p["value"] - g) <= 3 * p["std"]
    assert by[(None, "ambient_lux")]["nominal"] == 20.0
    assert abs(by[(None, "ambient_lux")]["value"] - 60.0) <= 3 * by[(None, "ambient_lux")]["std"]
    r0 = obj["residuals"][0]
    assert set(r0) >= {"reading", "target", "measured", "predicted"} and r0["reading"] == 1
    file = json.loads(cal.read_text())
    assert file["config"]["path"] == str(STUDIO) and file["meter"]["class"] == "B"
    assert file["date"].endswith("Z")
    # predict with it: the key's light at the face scales with its gain
    main(["predict", str(STUDIO), "--json"])
    before = json.loads(capsys.readouterr().out)["targets"][0]
    main(["predict", str(STUDIO), "--json", "--calibration", str(cal)])
    after = json.loads(capsys.readouterr().out)["targets"][0]
    g = by[("key", "gain")]["value"]
    assert after["contributions"]["key"] == pytest.approx(
        before["contributions"]["key"] * g, rel=0.08)  # the aim changes it a little too


def test_the_config_can_name_its_calibration(filled, tmp_path, capsys):
    d, readings = filled
    cal = d / "cal2.json"
    assert main(["calibrate", str(STUDIO), "--readings", str(readings), "--out", str(cal)]) == 0
    capsys.readouterr()
    cfg = tmp_path / "studio.toml"
    shutil.copy(STUDIO, cfg)
    with open(cfg, "a", encoding="utf-8") as f:
        f.write(f'\n[calibration]\nfile = "{cal}"\n')
    main(["predict", str(cfg), "--json"])
    named = json.loads(capsys.readouterr().out)
    main(["predict", str(STUDIO), "--json", "--calibration", str(cal)])
    given = json.loads(capsys.readouterr().out)
    assert named["targets"] == given["targets"]
    assert named["ambient_lux"] != 20.0


def test_a_calibration_for_other_lamps_is_refused(filled, tmp_path):
    d, readings = filled
    cal = d / "cal3.json"
    assert main(["calibrate", str(STUDIO), "--readings", str(readings), "--out", str(cal)]) == 0
    other = tmp_path / "other.toml"
    other.write_text(STUDIO.read_text().replace("intensity_cd = 12000.0",
                                                "intensity_cd = 15000.0"))
    code, out, err = rig("predict", str(other), "--calibration", str(cal))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert str(cal) in err and "lamp 'key' intensity_cd is 12000 there and 15000" in err
    gone = ROOT / "configs" / "set-with-flag.toml"
    code, _, err = rig("plan", str(gone), "--calibration", str(cal))
    assert code == 2 and "whose lamps differ" in err and "Traceback" not in err


@pytest.mark.parametrize("mutate, expect", [
    (lambda o: o["readings"][1]["lux"].update({"facee": 3.0}),
     "reading #2: lux: key 'facee': no target of this name in the config"),
    (lambda o: o["readings"][1]["lux"].update({"face": -3.0}),
     "reading #2: lux: key 'face': must be >= 0, got -3"),
    (lambda o: o["readings"][2]["points"][0].update({"lux": float("nan")}),
     "key 'lux': must be a number, got NaN"),
    (lambda o: o["readings"][0]["settings"]["lamps"]["key"].update({"level": 2}),
     "reading #1: settings: lamp 'key': key 'level': must be <= 1, got 2"),
    (lambda o: o["readings"][0]["settings"]["lamps"].update({"kee": {"level": 1}}),
     "reading #1: settings: lamp 'kee': no lamp of this name in the config"),
    (lambda o: o["readings"][3]["lux"].update({"face": None}),
     "reading #4: lux: key 'face': has no value yet"),
    (lambda o: o.update({"meter": {"class": "D"}}),
     "meter: key 'class': must be one of L, A, B, C; got 'D'"),
    (lambda o: o.update({"meter": {"class": "B", "uncertainty": 0.1}}),
     "give either 'class'"),
    (lambda o: o["readings"][0].update({"lx": {}}), "reading #1: key 'lx': unknown key"),
])
def test_bad_readings_are_one_line_errors(filled, tmp_path, mutate, expect):
    _, readings = filled
    obj = json.loads(readings.read_text())
    mutate(obj)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(obj))
    out_file = tmp_path / "cal.json"
    code, out, err = rig("calibrate", str(STUDIO), "--readings", str(bad), "--out",
                         str(out_file))
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and str(bad) in err and expect in err, err
    assert not out_file.exists()


def test_outliers_left_out_never_leave_more_parameters_than_readings(tmp_path):
    """The readings-file example of docs/calibration.md (four readings): the fit left one out
    as an outlier and then fitted four parameters to the three left — the cyc's gain came out
    9e-11 "± 0.0068" although no reading it was fitted to depends on it (session 5)."""
    f = tmp_path / "readings.json"
    f.write_text(json.dumps({"version": 1, "meter": {"class": "B"}, "readings": [
        {"settings": {"lamps": {"key": {"level": 1.0}, "fill": {"level": 0.0}}},
         "lux": {"face": 812.0, "desk": 431.5}},
        {"settings": {"lamps": {"key": {"level": 0.0}, "fill": {"level": 1.0}}},
         "lux": {"face": 240.0},
         "points": [{"position": [1, 0, 0], "normal": [0, 0, 1], "lux": 95.0}]}]}))
    code, out, err = rig("calibrate", "configs/studio.toml", "--readings", str(f), "--json",
                         "--out", str(tmp_path / "cal.json"))
    assert code == 0, err
    got = json.loads(out)
    inliers = [r for r in got["residuals"] if not r["outlier"]]
    fitted = [p for p in got["parameters"] if p["fitted"]]
    assert 0 < len(fitted) <= len(inliers), (fitted, inliers)
    cyc = next(p for p in got["parameters"] if p["lamp"] == "cyc" and p["name"] == "gain")
    assert not cyc["fitted"] and cyc["value"] == 1.0 and cyc["reason"]
