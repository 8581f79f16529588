"""The [rig] patch: parsing errors name file, object and key; maps against hand values."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from rig.errors import ConfigError, LimitError
from rig.patch import device_limits
from tests.rig_devices.conftest import LAMPS


def test_modbus_maps_by_hand(write_config):
    cfg = write_config("modbus-rtu:/dev/null?baud=115200")
    key = cfg.patch.lamps["key"]
    lamp = cfg.scene.lamp("key")
    v = key.device_values(lamp)
    # level 0.8 * 65535 = 52428; doors -20° * 100 steps/° = -2000 ...; cone 25° -> 2500
    assert v == {"level": 52428, "door_x_min": -2000, "door_x_max": 2000,
                 "door_y_min": -1800, "door_y_max": 1500, "cone": 2500}
    back = cfg.patch.lamps["back"]
    vb = back.device_values(cfg.scene.lamp("back"))
    # back: no door map -> register defaults (open, ±9000); cone 500 + 50*18 = 1400
    assert vb["cone"] == 1400 and vb["door_x_min"] == -9000 and vb["door_y_max"] == 9000
    tw = back.twin_values(vb)
    assert tw["cone_deg"] == pytest.approx(18.0) and tw["level"] == pytest.approx(0.7, abs=1e-5)


def test_dmx_maps_by_hand(write_config):
    cfg = write_config("dmx:/dev/null", kind="dmx")
    key = cfg.patch.lamps["key"]
    # 16-bit level 0.8 -> 52428; zoom 25° over [10, 50] -> 15/40 * 65535 = 24575.6 -> 24576
    assert key.device_values(cfg.scene.lamp("key")) == {"level": 52428, "zoom": 24576}
    back = cfg.patch.lamps["back"]
    assert back.device_values(cfg.scene.lamp("back")) == {"level": round(0.7 * 255)}
    assert back.footprint == 1 and key.footprint == 4


def test_limits_refused_with_lamp_and_key(write_config):
    cfg = write_config("modbus-rtu:/dev/null?baud=115200")
    key = cfg.patch.lamps["key"]
    lamp = replace(cfg.scene.lamp("key"), cone=math.radians(70.0))
    with pytest.raises(LimitError) as e:
        key.device_values(lamp)
    assert "lamp 'key'" in str(e.value) and "cone_deg" in str(e.value)
    assert "0..6000 steps" in str(e.value)


def test_device_limits_for_the_planner(write_config):
    lim = device_limits(write_config("modbus-tcp:127.0.0.1:5020"))
    assert lim["key"]["level_step"] == pytest.approx(1 / 65535)
    assert lim["key"]["cone_deg"] == (0.0, 60.0)
    assert lim["key"]["cone_step_deg"] == pytest.approx(0.01)
    assert lim["key"]["doors_deg"]["x_min"] == (-90.0, 90.0)
    assert lim["back"]["cone_deg"] == (-10.0, 110.0) and lim["back"]["doors_deg"] is None
    dmx = device_limits(write_config("dmx:/dev/null", kind="dmx"))
    assert dmx["back"]["level_step"] == pytest.approx(1 / 255)
    assert dmx["key"]["cone_deg"] == (10.0, 50.0)


RIG_OK = """
[rig]
[[rig.lamps]]
lamp = "key"
bus = "sim"
unit = 1
"""


@pytest.mark.parametrize("patch,key,words", [
    ('[[rig.lamps]]\nlamp = "key"\nbus = "sim"\nunit = 3\n', "lamp", "patched twice"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "sim"\nunit = 1\n', "unit", "already lamp 'key'"),
    ('[[rig.lamps]]\nlamp = "nope"\nbus = "sim"\nunit = 2\n', "lamp", "no lamp named"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "sim"\nunit = 248\n', "unit", "<= 247"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "serial:/dev/x"\nunit = 2\n', "bus",
     "unknown backend"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "dmx:/dev/x"\nunit = 2\n', "bus", "cannot carry"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "modbus-rtu:/dev/x?bod=9600"\nunit = 2\n', "bus",
     "unknown option 'bod'"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "sim"\nunit = 2\nuint = 3\n', "uint",
     "did you mean"),
    ('[[rig.lamps]]\nlamp = "back"\nbus = "sim"\nunit = 2\ndmx = 4\n', "unit", "not both"),
])
def test_patch_errors(tmp_path, patch, key, words):
    from rig.config import load_config
    p = tmp_path / "bad.toml"
    p.write_text(LAMPS + RIG_OK + patch, encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert str(p) in msg and f"key '{key}'" in msg and words in msg


def test_dmx_overlap_and_range(tmp_path):
    from rig.config import load_config
    base = LAMPS + "[rig]\n"
    a = '[[rig.lamps]]\nlamp = "key"\nbus = "dmx:/dev/x"\ndmx = 10\nbits = 16\n'
    b = '[[rig.lamps]]\nlamp = "back"\nbus = "dmx:/dev/x"\ndmx = 11\n'
    p = tmp_path / "overlap.toml"
    p.write_text(base + a + b, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"channels 11..11 overlap lamp 'key' \(10..11\)"):
        load_config(p)
    p.write_text(base + b.replace("dmx:/dev/x", "dmx:/dev/y") + a, encoding="utf-8")
    load_config(p)  # different universes: no overlap
    p.write_text(base + a.replace("dmx = 10", "dmx = 512"), encoding="utf-8")
    with pytest.raises(ConfigError, match="run past 512"):
        load_config(p)
