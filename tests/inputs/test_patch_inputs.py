"""The patch's limit errors name the file; a step map that would lose the setting in its
conversion to whole steps is refused (issue 11 §6)."""

from __future__ import annotations

import math

import pytest

from rig.cli import main
from tests.inputs.conftest import GOOD, assert_one_line_error

CONE = "cone = { steps_per_deg = 100.0, offset = 0, min = 0, max = 6000 }"


def test_a_limit_error_names_the_file(tmp_path, capsys, good):
    cfg, _ = good
    st = tmp_path / "wide.json"
    st.write_text('{"lamps": {"key": {"cone_deg": 90}}}')
    code = main(["apply", str(st), "--config", str(cfg), "--dry-run"])
    # 90° · 100 steps/° = 9000 steps, past the travel 0..6000 (0..60°)
    assert_one_line_error(code, capsys.readouterr().err, "good.toml", "lamp 'key'",
                          "key 'cone_deg'", "90° needs 9000 steps", "0..6000 steps (0..60°)",
                          "nothing was sent")


@pytest.mark.parametrize("spd, words", [
    ("1e-300", ("must resolve 1°", "got 1e-300", "one step would be 1e+300°")),
    ("0.5", ("must resolve 1°", "one step would be 2°")),
    ("-0.999", ("must resolve 1°",)),
    ("0.0", ("must resolve 1°", "infinitely many degrees")),
])
def test_a_step_map_that_loses_the_setting_is_refused(tmp_path, capsys, spd, words):
    cfg = tmp_path / "coarse.toml"
    cfg.write_text(GOOD.replace(CONE, CONE.replace("100.0", spd)))
    code = main(["apply", str(tmp_path / "nope.json"), "--config", str(cfg), "--dry-run"])
    assert_one_line_error(code, capsys.readouterr().err, "coarse.toml",
                          "[rig] lamp 'key': cone", "key 'steps_per_deg'", *words)


def test_a_travel_that_reaches_no_angle_is_refused(tmp_path, capsys):
    cfg = tmp_path / "far.toml"
    cfg.write_text(GOOD.replace(CONE, CONE.replace("offset = 0", "offset = -1e6")))
    code = main(["predict", str(cfg)])
    # 0..6000 steps at offset −1e6, 100 steps/°: 10000..10060°
    assert_one_line_error(code, capsys.readouterr().err, "far.toml", "[rig] lamp 'key': cone",
                          "key 'offset'", "reaches 10000..10060°")


@pytest.mark.parametrize("spd", [1.0, -1.0, 3.7])
def test_the_coarsest_accepted_map_sends_every_cone_within_half_a_step(tmp_path, spd):
    """The rule's promise, by hand: with |steps_per_deg| >= 1 the cone the device is sent,
    converted back, is within half a step (<= 0.5°) of the cone asked for."""
    from dataclasses import replace

    from rig.config import load_config

    off = 0 if spd > 0 else 6000
    cfg = tmp_path / "c.toml"
    cfg.write_text(GOOD.replace(CONE, f"cone = {{ steps_per_deg = {spd}, offset = {off}, "
                                "min = 0, max = 6000 }"))
    c = load_config(cfg)
    lp, lamp = c.patch.lamps["key"], c.scene.lamp("key")
    for deg in (0.3, 1.0, 7.25, 20.0, 33.3, 59.9):
        steps = lp.device_values(replace(lamp, cone=math.radians(deg)))["cone"]
        assert steps == round(off + spd * deg)  # the map, by hand
        assert abs((steps - off) / spd - deg) <= 0.5 / abs(spd) + 1e-12 <= 0.5 + 1e-12
