"""Small helpers shared by the rig-controller tests."""

from __future__ import annotations

from rig.apply import ApplyResult, Options, apply_settings
from rig.settings import parse_settings

CUE_NODES = {"key": {"level": 0.5, "cone_deg": 30.0,
                     "doors_deg": {"x_min": -10.0, "x_max": 12.0, "y_min": -8.0, "y_max": 9.0}},
             "back": {"level": 0.25, "cone_deg": 20.0}}
# by hand: 0.5·65535 = 32767.5 → 32768; 0.25·65535 = 16383.75 → 16384; doors 100 steps/°;
# key cone 100 steps/° → 3000; back cone 500 + 50·20 = 1500
EXPECT_NODES = {1: {"level_out": 32768, "door_x_min_pos": -1000, "door_x_max_pos": 1200,
                    "door_y_min_pos": -800, "door_y_max_pos": 900, "cone_pos": 3000},
                2: {"level_out": 16384, "cone_pos": 1500, "door_x_min_pos": -9000}}
CUE_DMX = {"key": {"level": 0.5, "cone_deg": 30.0}, "back": {"level": 0.25}}
# key 16-bit at 1: level 32768 = 0x80 0x00, zoom (30-10)/40 → 32768 = 0x80 0x00;
# back 8-bit at 5: 0.25·255 = 63.75 → 64
EXPECT_DMX = {1: 0x80, 2: 0x00, 3: 0x80, 4: 0x00, 5: 64}


def apply_cue(cfg, cue: dict, **opts) -> ApplyResult:
    settings = parse_settings({"lamps": cue}, "<cue>", cfg.scene)
    return apply_settings(cfg.patch, cfg.scene, settings, Options(**opts))
