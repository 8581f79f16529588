"""A misspelt required key is reported as the unknown key with its did-you-mean, not as the
required key's absence (issue 11 §3): unknown keys are checked before required ones, in
every section type."""

from __future__ import annotations

import pytest

from rig.cli import main
from tests.inputs.conftest import GOOD, assert_one_line_error

CASES = [  # (line of GOOD, its misspelling, the object named, the right key)
    ("intensity_cd = 1000.0", "intensty_cd = 100", "lamp 'key'", "intensity_cd"),
    ("position = [0.0, 0.0, 3.0]", "positon = [0.0, 0.0, 3.0]", "lamp 'key'", "position"),
    ("aim = [0.0, 0.0, -1.0]", "aimm = [0.0, 0.0, -1.0]", "lamp 'key'", "aim"),
    ('name = "key"', 'nme = "key"', "lamp #1", "name"),
    ("position = [0.0, 0.0, 0.0]", "positio = [0.0, 0.0, 0.0]", "target 'desk'", "position"),
    ('primitive = "quad"', 'primitve = "quad"', "mesh 'floor'", "primitive"),
    ("size = [4.0, 4.0]", "sizes = [4.0, 4.0]", "mesh 'floor'", "size"),
    ("look_at = [0.0, 0.0, 0.5]", "lookat = [0.0, 0.0, 0.5]", "camera 'top'", "look_at"),
    ('mesh = "floor"', 'meshes = "floor"', "grid 'g'", "mesh"),
    ('ratio = "2:1"', 'ration = "2:1"', "ratio #1", "ratio"),
    ("lux_max = 1000.0", "luxmax = 1000.0", "spill 'cyc'", "lux_max"),
    ('bus = "sim"', 'buss = "sim"', "[rig] lamp 'key'", "bus"),
    ("unit = 1", "unti = 1", "[rig] lamp 'key'", "unit"),
    ('lamp = "key"', 'lamps = "key"', "[rig] lamp #1", "lamp"),
    ("{ steps_per_deg = 100.0,", "{ step_per_deg = 100.0,", "[rig] lamp 'key': cone",
     "steps_per_deg"),
]


@pytest.mark.parametrize("line, typo, where, right", CASES, ids=[c[1] for c in CASES])
def test_a_misspelt_required_key_is_the_unknown_key(tmp_path, capsys, line, typo, where,
                                                    right):
    assert GOOD.count(line) == 1
    cfg = tmp_path / "typo.toml"
    cfg.write_text(GOOD.replace(line, typo))
    code = main(["predict", str(cfg)])
    bad = typo.strip("{ ").split("=")[0].strip()
    assert_one_line_error(code, capsys.readouterr().err, "typo.toml", where, f"key '{bad}'",
                          f"unknown key (did you mean '{right}'?)")


def test_settings_file_typo(tmp_path, capsys, good):
    cfg, _ = good
    st = tmp_path / "typo.json"
    st.write_text('{"lamsp": {"key": {"level": 0.5}}}')
    code = main(["predict", str(cfg), "--settings", str(st)])
    assert_one_line_error(code, capsys.readouterr().err, "typo.json", "key 'lamsp'",
                          "did you mean 'lamps'?")


def test_a_missing_key_without_a_near_typo_is_still_required(tmp_path, capsys):
    cfg = tmp_path / "miss.toml"
    cfg.write_text(GOOD.replace("intensity_cd = 1000.0", "brightness = 1000.0"))
    code = main(["predict", str(cfg)])
    assert_one_line_error(code, capsys.readouterr().err, "miss.toml", "lamp 'key'",
                          "key 'intensity_cd'", "is required but missing")
