"""Bad input: one clear message naming file, object and key; exit status 2; no traceback."""

import json
import subprocess
import sys

import pytest

from rig.cli import main

GOOD_LAMP = """
[[lamps]]
name = "key"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
"""
GOOD_TARGET = """
[[targets]]
name = "desk"
position = [0.0, 0.0, 0.0]
"""


def run(tmp_path, text: str, capsys, *extra: str) -> tuple[int, str]:
    cfg = tmp_path / "rig.toml"
    cfg.write_text(text)
    code = main(["predict", str(cfg), *extra])
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize("lamp_line,key,words", [
    ("intensity = 5.0", "intensity", "unknown key (did you mean 'intensity_cd'?)"),
    ("intensity_cd = -5.0", "intensity_cd", "must be >= 0"),
    ("intensity_cd = nan", "intensity_cd", "NaN"),
    ("intensity_cd = inf", "intensity_cd", "finite"),
    ("intensity_cd = \"bright\"", "intensity_cd", "must be a number, got string 'bright'"),
    ("aim = [0.0, 0.0, 0.0]", "aim", "zero-length"),
    ("aim = [0.0, 1.0]", "aim", "list of 3 numbers"),
    ("level = 1.5", "level", "must be <= 1"),
    ("level = -0.1", "level", "must be >= 0"),
    ("cone_deg = 200.0", "cone_deg", "must be <= 180"),
    ("doors_deg = { x_min = 20.0, x_max = -20.0 }", "doors_deg.x_min", "must be <= x_max"),
    ("flaps = { y_min = 2.0, y_max = 1.0 }", "flaps.y_min", "must be <= y_max"),
    ("flaps = { w_min = 2.0 }", "flaps.w_min", "unknown key"),
    ("dimmer_curve = \"cubic\"", "dimmer_curve", "must be 'linear', 'square' or a table"),
    ("dimmer_curve = [[0.0, 0.0], [0.6, 0.5], [0.5, 1.0], [1.0, 1.0]]", "dimmer_curve",
     "strictly increasing"),
    ("concentration = -1.0", "concentration", "must be >= 0"),
    ("color = [0.0, 0.0, 0.0]", "color", "black"),
    ("attenuation = [0.0, 0.0, 0.0]", "attenuation", "must not all be 0"),
])
def test_bad_lamp_keys(tmp_path, capsys, lamp_line, key, words):
    # the good lamp, with the line that sets the same key replaced by the bad one
    bad_key = lamp_line.split("=")[0].strip()
    lines = [ln for ln in GOOD_LAMP.strip().splitlines() if not ln.startswith(bad_key + " ")]
    code, err = run(tmp_path, "\n".join([*lines, lamp_line]) + "\n" + GOOD_TARGET, capsys)
    assert code == 2
    assert err.startswith("rig: error: ") and err.count("\n") == 1, err
    assert "rig.toml" in err and "lamp 'key'" in err and f"key '{key}'" in err, err
    assert words in err, err


@pytest.mark.parametrize("target_line,key,words", [
    ("normal = [0.0, 0.0, 0.0]", "normal", "zero-length"),
    ("lux = -3.0", "lux", "must be >= 0"),
    ("positon = [1.0, 2.0, 3.0]", "positon", "did you mean 'position'"),
    ("material = { k_d = 1.2 }", "k_d", "must be <= 1"),
])
def test_bad_target_keys(tmp_path, capsys, target_line, key, words):
    text = GOOD_LAMP + GOOD_TARGET.replace('name = "desk"', 'name = "desk"\n' + target_line)
    code, err = run(tmp_path, text, capsys)
    assert code == 2
    assert "target 'desk'" in err and f"key '{key}'" in err and words in err, err


def test_missing_required_key_names_it(tmp_path, capsys):
    code, err = run(tmp_path, GOOD_LAMP.replace("position = [0.0, 0.0, 3.0]\n", "")
                    + GOOD_TARGET, capsys)
    assert code == 2
    assert "lamp 'key'" in err and "key 'position'" in err and "required" in err


def test_unknown_section_and_duplicate_names(tmp_path, capsys):
    code, err = run(tmp_path, GOOD_LAMP + GOOD_TARGET + "\n[lamp]\nname = 'x'\n", capsys)
    assert code == 2 and "key 'lamp'" in err and "unknown key" in err
    code, err = run(tmp_path, GOOD_LAMP + GOOD_LAMP + GOOD_TARGET, capsys)
    assert code == 2 and "two lamps are named 'key'" in err


def test_missing_file_and_broken_toml(tmp_path, capsys):
    assert main(["predict", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml: no such file" in capsys.readouterr().err
    code, err = run(tmp_path, "[[lamps]\nname=", capsys)
    assert code == 2 and "not valid TOML" in err


def test_bad_settings_file(tmp_path, capsys):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(GOOD_LAMP + GOOD_TARGET)
    s = tmp_path / "s.json"
    cases = [
        ({"lamps": {"ghost": {"level": 0.5}}}, "lamp 'ghost'", "no lamp of this name"),
        ({"lamps": {"key": {"level": 2}}}, "key 'level'", "must be <= 1"),
        ({"lamps": {"key": {"levle": 0.5}}}, "key 'levle'", "did you mean 'level'"),
        ({"lamps": {"key": {"doors_deg": {"y_min": 10, "y_max": -10}}}},
         "key 'doors_deg.y_min'", "must be <= y_max"),
    ]
    for data, key, words in cases:
        s.write_text(json.dumps(data))
        assert main(["predict", str(cfg), "--settings", str(s)]) == 2
        err = capsys.readouterr().err
        assert "s.json" in err and key in err and words in err, err


def test_real_process_prints_no_traceback(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(GOOD_LAMP.replace("1000.0", "-1.0") + GOOD_TARGET)
    r = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(cfg)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert r.stderr.strip() == (f"rig: error: {cfg}: lamp 'key': key 'intensity_cd': "
                                "must be >= 0, got -1")
