"""A config with every section type, and the check every bad-input test makes."""

from __future__ import annotations

import pytest

GOOD = """
[scene]
ambient_lux = 0.0

[[scene.meshes]]
name = "floor"
primitive = "quad"
size = [4.0, 4.0]

[[lamps]]
name = "key"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
cone_deg = 30.0

[[targets]]
name = "desk"
position = [0.0, 0.0, 0.0]
lux = 50.0

[[targets]]
name = "wall"
position = [1.0, 0.0, 0.0]

[[cameras]]
name = "top"
position = [0.0, -3.0, 3.0]
look_at = [0.0, 0.0, 0.5]
resolution = [8, 6]

[[grids]]
name = "g"
mesh = "floor"
spacing = 1.0

[brief]
move = ["level"]

[[brief.ratio]]
targets = ["desk", "wall"]
ratio = "2:1"
weight = 0.1

[[brief.spill]]
name = "cyc"
targets = ["wall"]
lux_max = 1000.0

[rig]
timeout_s = 5.0

[[rig.lamps]]
lamp = "key"
bus = "sim"
unit = 1
cone = { steps_per_deg = 100.0, offset = 0, min = 0, max = 6000 }
"""
GOOD_SETTINGS = '{"version": 1, "lamps": {"key": {"level": 0.5, "cone_deg": 20.0}}}'


@pytest.fixture
def good(tmp_path):
    """(config path, settings path) of a good config and settings file."""
    cfg, st = tmp_path / "good.toml", tmp_path / "good.json"
    cfg.write_text(GOOD)
    st.write_text(GOOD_SETTINGS)
    return cfg, st


def assert_one_line_error(code: int, err: str, fname: str, *words: str) -> None:
    """rc 2, one line on stderr naming the file (and ``words``: the object, the key, the
    reason), no traceback."""
    assert code == 2, (code, err)
    assert err.startswith("rig: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and fname in err, err
    for w in words:
        assert w in err, (w, err)
