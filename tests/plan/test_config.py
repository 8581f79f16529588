"""The [brief] section and `rig plan`: keys, contradictions named by key, JSON, --out."""

from __future__ import annotations

import json
import math
import textwrap

import pytest

from rig.api import plan
from rig.cli import main
from rig.config import load_config
from rig.errors import ConfigError
from rig.settings import load_settings
from twin.plan import Band, LuxWish, Ratio, Spill, Uniformity
from twin.prediction import predict

BASE = """
[[lamps]]
name = "key"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 2000.0
concentration = 0.0
level = 0.5

[[lamps]]
name = "fill"
position = [4.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 2000.0
concentration = 0.0
level = 0.5

[[targets]]
name = "face"
position = [0.0, 0.0, 0.0]
{face}

[[targets]]
name = "cheek"
position = [4.0, 0.0, 0.0]
{cheek}
"""


def write(tmp_path, face="lux = 180.0", cheek="", brief=""):
    p = tmp_path / "rig.toml"
    p.write_text(BASE.format(face=face, cheek=cheek) + textwrap.dedent(brief))
    return p


def test_target_keys_and_brief_tables(tmp_path):
    cfg = load_config(write(tmp_path, cheek="lux_min = 50.0\nlux_max = 120.0", brief="""
        [brief]
        least_change = 0.5
        tolerance_pct = 2
        [[brief.ratio]]
        targets = ["face", "cheek"]
        ratio = "2:1"
        [[brief.uniformity]]
        name = "floor"
        targets = ["face", "cheek"]
        min = 0.4
        [[brief.spill]]
        targets = ["cheek"]
        lux_max = 200
        [brief.lamps.fill]
        move = ["level", "doors", "cone"]
        level = [0.1, 0.9]
        cone_deg = [10, 40]
        doors_deg = { x_min = [-45, 0] }
        doors_step_deg = 0.5
        """))
    br = cfg.brief
    kinds = [type(w) for w in br.wishes]
    assert kinds == [LuxWish, Band, Ratio, Uniformity, Spill]
    assert br.wishes[2].ratio == 2.0 and not br.wishes[2].hard
    assert br.wishes[1].hard and br.wishes[1].lux_max == 120.0
    assert br.least_change == 0.5 and br.tolerance == 0.02
    fill = br.freedom("fill")
    assert fill.level == (0.1, 0.9)
    assert fill.cone == pytest.approx((math.radians(10), math.radians(40)))
    assert fill.doors[0] == pytest.approx((math.radians(-45), 0.0))
    assert fill.doors[1] == pytest.approx((0.0, math.radians(90)))  # default range
    assert fill.door_step == pytest.approx(math.radians(0.5))
    assert br.freedom("key").cone is None and br.freedom("key").level == (0.0, 1.0)


def test_doors_without_ranges_get_the_defaults(tmp_path):
    br = load_config(write(tmp_path, brief='[brief]\nmove = ["level", "doors"]\n')).brief
    key = br.freedom("key")
    got = [v for rng in key.doors for v in rng]
    assert got == pytest.approx([math.radians(a) for a in (-90, 0, 0, 90, -90, 0, 0, 90)])
    assert key.level_step == pytest.approx(1 / 65535)


@pytest.mark.parametrize("face,cheek,brief,key,where", [
    ("lux_min = 300.0\nlux_max = 200.0", "", "", "lux_min", "target 'face'"),
    ("", "", '[[brief.ratio]]\ntargets = ["face", "cheek"]\nratio = "2:0"\n', "ratio",
     "ratio"),
    ("lux = 0.0", "", '[[brief.ratio]]\ntargets = ["face", "cheek"]\nratio = 2\n', "ratio",
     "ratio"),
    ("", "", '[[brief.uniformity]]\ntargets = ["face", "nose"]\nmin = 0.5\n', "targets",
     "uniformity"),
    ("", "", '[brief]\nmove = ["level", "zoom"]\n', "move", "[brief]"),
    ("", "", '[brief.lamps.fill]\ncone_deg = [40, 10]\nmove = ["cone"]\n', "cone_deg",
     "fill"),
    ("", "", '[brief.lamps.spot]\nmove = ["level"]\n', "spot", "lamps"),
    ("", "", '[brief]\nleast_chnage = 1\n', "least_chnage", "[brief]"),
    ("measure = \"sideways\"\nlux = 3.0", "", "", "measure", "target 'face'"),
])
def test_contradictions_name_the_key(tmp_path, face, cheek, brief, key, where):
    path = write(tmp_path, face=face, cheek=cheek, brief=brief)
    with pytest.raises(ConfigError) as exc:
        load_config(path).brief  # noqa: B018 (the parse raises)
    assert exc.value.key == key
    assert where in str(exc.value) and str(path) in str(exc.value)


def test_plan_config_without_a_brief_section(tmp_path):
    res = plan(load_config(write(tmp_path, cheek="lux = 90.0"))).result
    assert res.success
    assert res.prediction.lux[0] == pytest.approx(180.0, rel=0.005)
    assert res.prediction.lux[1] == pytest.approx(90.0, rel=0.005)


def test_cli_json_and_out_round_trip(tmp_path, capsys):
    path = write(tmp_path, cheek="lux = 90.0")
    out = tmp_path / "settings.json"
    assert main(["plan", str(path), "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["success"] is True and doc["message"] == "every wish is met"
    assert doc["settings"] == json.loads(out.read_text())
    face = next(t for t in doc["targets"] if t["name"] == "face")
    assert face["wish"] == 180.0 and face["lux"] == pytest.approx(180.0, rel=0.005)
    assert face["wishes"][0]["met"] is True
    cfg = load_config(path)
    again = predict(cfg.scene.with_settings(load_settings(out, cfg.scene)))
    assert again.lux[0] == pytest.approx(face["lux"], rel=1e-5)


def test_cli_table_reports_the_miss(tmp_path, capsys):
    path = write(tmp_path, face="lux = 400.0")  # key + fill at 100%: 222.2 + 48 = 270.2 lx
    assert main(["plan", str(path)]) == 0
    text = capsys.readouterr().out
    assert "plan FAILED" in text
    assert "key, fill at 100% still 129.8 lux short on 'face'" in text


def test_cli_contradiction_is_one_line_exit_2(tmp_path, capsys):
    path = write(tmp_path, face="lux_min = 300.0\nlux_max = 200.0")
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "lux_min" in err and "Traceback" not in err


def test_a_brief_section_reads_the_patch_limits():
    """[brief] is parsed after [rig], so the planner sees what the devices can do: the 8-bit
    DMX dimmer's step and the lamp node's cone travel (0..6000 steps at 100 steps/°)."""
    import tomllib
    from pathlib import Path

    from rig.config import parse_config

    path = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["brief"] = {"move": ["level", "cone"]}
    by = {f.lamp: f for f in parse_config(data, str(path)).brief.lamps}
    assert by["cyc"].level_step == pytest.approx(1.0 / 255.0)
    assert by["key"].cone == pytest.approx((0.0, math.radians(60.0)))
    assert by["key"].level_step == pytest.approx(1.0 / 65535.0)
