"""`rig predict` end to end: analytic values through the config, JSON and settings files."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rig.cli import main

CONFIG = """
[scene]
ambient_lux = 10.0

[[lamps]]
name = "spot"
position = [0.0, 0.0, 4.0]
aim_at = [0.0, 0.0, 0.0]
intensity_cd = 16000.0
concentration = 3.0
cone_deg = 40.0
doors_deg = { x_min = -30.0, x_max = 30.0 }
dimmer_curve = "square"
level = 0.5

[[lamps]]
name = "bulb"
position = [3.0, 0.0, 4.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 900.0
concentration = 0.0
color = [1.0, 0.0, 0.0]

[[targets]]
name = "centre"
position = [0.0, 0.0, 0.0]
lux = 300.0

[[targets]]
name = "side"
position = [3.0, 0.0, 0.0]
"""


def spot(h: float, r: float, c: float = 3.0) -> float:
    return 16000.0 * h ** (c + 1) / (h * h + r * r) ** ((c + 3) / 2)


def bulb(h: float, r: float) -> float:
    return 900.0 * h / (h * h + r * r) ** 1.5


def predict_json(tmp_path, capsys, *extra: str) -> dict:
    cfg = tmp_path / "rig.toml"
    cfg.write_text(CONFIG)
    assert main(["predict", str(cfg), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_carries_the_analytic_lux(tmp_path, capsys):
    out = predict_json(tmp_path, capsys)
    t = {d["name"]: d for d in out["targets"]}
    # centre: spot at 4 m on axis, square-law dimmer at 0.5 → output 0.25; bulb at r = 3
    want_c = 0.25 * spot(4.0, 0.0) + bulb(4.0, 3.0) + 10.0
    # side: 3 m off the spot's axis: γ = atan(3/4) = 36.9° < 40° cone, door atan(x/z) = 36.9°
    # > 30° → cut by the door; the bulb straight above
    want_s = bulb(4.0, 0.0) + 10.0
    assert t["centre"]["lux"] == pytest.approx(want_c, rel=1e-5)
    assert t["side"]["lux"] == pytest.approx(want_s, rel=1e-5)
    assert t["centre"]["wish"] == 300.0
    # the red bulb's light is all in the red channel; the ambient is white
    assert t["side"]["rgb"][1] == pytest.approx(10.0, rel=1e-5)
    assert t["side"]["rgb"][0] == pytest.approx(bulb(4.0, 0.0) / 0.2126 + 10.0, rel=1e-5)
    assert set(t["centre"]["contributions"]) == {"spot", "bulb"}


def test_settings_file_changes_level_and_doors(tmp_path, capsys):
    s = tmp_path / "settings.json"
    s.write_text(json.dumps({"lamps": {"spot": {"level": 1.0, "doors_deg": {"x_max": 40.0},
                                                "cone_deg": 38.0}}}))
    out = predict_json(tmp_path, capsys, "--settings", str(s))
    t = {d["name"]: d for d in out["targets"]}
    assert t["centre"]["lux"] == pytest.approx(spot(4.0, 0.0) + bulb(4.0, 3.0) + 10.0, rel=1e-5)
    # spot → side: lamp frame aim −z, +x = world −x, so world +3 m is lamp x = −3: the x_min
    # door (−30°) still cuts it although x_max opened to 40°
    assert t["side"]["lux"] == pytest.approx(bulb(4.0, 0.0) + 10.0, rel=1e-5)
    s.write_text(json.dumps({"lamps": {"spot": {"level": 1.0,
                                                "doors_deg": {"x_min": -40.0}}}}))
    out = predict_json(tmp_path, capsys, "--settings", str(s))
    side = {d["name"]: d for d in out["targets"]}["side"]
    assert math.degrees(math.atan(3 / 4)) < 40.0
    assert side["lux"] == pytest.approx(spot(4.0, 3.0) + bulb(4.0, 0.0) + 10.0, rel=1e-5)


def test_table_output_names_targets_and_lamps(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(CONFIG)
    r = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(cfg)],
                       capture_output=True, text=True, check=True)
    lines = r.stdout.splitlines()
    assert lines[0].split()[:3] == ["target", "lux", "wish"]
    centre = next(ln for ln in lines if ln.startswith("centre"))
    assert f"{0.25 * spot(4, 0) + bulb(4, 3) + 10:,.1f}" in centre and "spot" in centre


def test_shipped_example_runs():
    example = Path(__file__).parents[2] / "configs/studio.toml"
    r = subprocess.run([sys.executable, "-m", "rig.cli", "predict", str(example), "--json"],
                       capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    assert [t["name"] for t in out["targets"]][:2] == ["face", "desk"]
    assert all(t["lux"] >= 20.0 for t in out["targets"])  # at least the ambient
