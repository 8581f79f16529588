"""The console's pieces in-process: the output rules, fades, the cue file's checks, and a
console on a config without a patch (the twin only)."""

from __future__ import annotations

import json
import time

import pytest

from rig.config import parse_config
from rig.console import model
from rig.console.cues import CueStore
from rig.console.service import Console
from rig.errors import ConfigError
from tests.console.serving import BULBS, bulbs_lux

TWIN_ONLY = BULBS[:BULBS.index("[rig]")]


@pytest.fixture
def patched(tmp_path):
    import tomllib

    return parse_config(tomllib.loads(BULBS), str(tmp_path / "bulbs.toml"))


def test_output_rules(patched):
    p = patched.patch
    kw = {"patch": p}
    assert model.output_level("side", 0.8, grand_master=0.5, blackout=False, park=None,
                              **kw) == 0.4
    assert model.output_level("side", 0.8, grand_master=0.5, blackout=False, park=0.7,
                              **kw) == 0.7  # park ignores the grand master
    assert model.output_level("side", 0.8, grand_master=1.0, blackout=True, park=0.7,
                              **kw) == 0.0  # blackout wins over park
    assert model.output_level("bulb", 0.9, grand_master=1.0, blackout=False, park=1.0,
                              **kw) == 0.9  # kept inside the patch's level_max


def test_lerp_is_linear_in_level_cone_and_doors(patched):
    import math

    a = patched.scene.lamp("bulb")
    b = a.__class__(**{**a.__dict__, "level": 0.9, "cone": math.radians(40.0),
                       "doors": a.doors.__class__(-0.2, 0.4, -0.6, 0.8)})
    m = model.lerp_lamp(a, b, 0.25)
    assert m.level == pytest.approx(0.5 + 0.25 * 0.4)
    assert m.cone == pytest.approx(a.cone + 0.25 * (math.radians(40.0) - a.cone))
    assert m.doors.x_max == pytest.approx(a.doors.x_max + 0.25 * (0.4 - a.doors.x_max))
    assert model.lerp_lamp(a, b, 1.0) == b


@pytest.mark.parametrize("cues,msg", [
    ({"cues": [{"id": "1", "lamps": {"bulb": {"level": 2}}}]},
     "lamp 'bulb': key 'level': must be <= 1, got 2"),
    ({"cues": [{"id": "1", "fade_s": -2, "lamps": {}}]}, "key 'fade_s': must be a time"),
    ({"cues": [{"id": "1", "lamps": {"nope": {"level": 0.5}}}]}, "lamp 'nope': no lamp"),
    ({"cues": [{"id": "1"}, {"id": "1"}]}, "cue '1': key 'id': is there twice"),
    ({"cues": [{"id": "a b"}]}, "key 'id': must be 1..32 letters"),
    ({"cue": []}, "key 'cue': unknown key"),
])
def test_a_bad_cue_file_is_one_line_naming_file_cue_and_key(tmp_path, patched, cues, msg):
    f = tmp_path / "bulbs.cues.json"
    f.write_text(json.dumps(cues))
    with pytest.raises(ConfigError) as exc:
        CueStore(f, patched.scene)
    assert str(f) in str(exc.value) and msg in str(exc.value) and "\n" not in str(exc.value)


def test_a_console_without_a_patch_shows_the_twin_only(tmp_path):
    import tomllib

    cfg = parse_config(tomllib.loads(TWIN_ONLY), str(tmp_path / "twin.toml"))
    c = Console(cfg, str(tmp_path / "twin.cues.json"), ("sim",))
    c.start()
    try:
        c.set_lamp("loose", {"level": 1.0})  # nothing is patched: every lamp is the twin's
        c.set_lamp("bulb", {"level": 0.2, "flaps": {"x_max": 5.0}})
        end = time.monotonic() + 60
        while (c.state()["twin"]["version"] != c.state()["version"]) and \
                time.monotonic() < end:
            time.sleep(0.02)
        s = c.state()
        loose = 100.0 / (5.0 ** 2 + 2.0 ** 2) * (2.0 / (29.0 ** 0.5))
        assert s["targets"]["floor"]["lux"] == pytest.approx(bulbs_lux(0.2, 0.25) + loose,
                                                             rel=1e-9)
        assert s["patched"] is False and s["lamps"]["bulb"]["reported"] is None
        cue = c.record({"fade_s": 0.5})
        assert cue.id == "1" and json.loads((tmp_path / "twin.cues.json").read_text())
    finally:
        last, dropped = c.close()
    assert last == {} and dropped == 0


@pytest.mark.parametrize("args,msg", [
    (["--listen", "127.0.0.1:99999"], "rig: error: key '--listen': must be HOST:PORT with a "
                                      "port 0..65535, got '127.0.0.1:99999'"),
    (["--listen", "nowhere.invalid:8080"], "rig: error: key '--listen': host "
                                           "'nowhere.invalid' does not resolve"),
    (["--token", " "], "rig: error: key '--token': must not be empty"),
])
def test_serve_refuses_bad_options_in_one_line(tmp_path, capsys, args, msg):
    from rig.cli import main

    cfg = tmp_path / "bulbs.toml"
    cfg.write_text(BULBS)
    assert main(["serve", str(cfg), *args]) == 2
    err = capsys.readouterr().err
    assert err.strip() == msg and err.count("\n") == 1


def test_serve_refuses_a_bad_config_or_cue_file_or_a_port_in_use(tmp_path, capsys):
    import socket

    from rig.cli import main

    cfg = tmp_path / "bulbs.toml"
    cfg.write_text(BULBS.replace("level_max = 0.9", "level_max = 1.9"))
    assert main(["serve", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert f"{cfg}: [rig] lamp 'bulb': key 'level_max'" in err and err.count("\n") == 1
    cfg.write_text(BULBS)
    (tmp_path / "bulbs.cues.json").write_text('{"cues": [{"id": "1", "fade_s": "slow"}]}')
    assert main(["serve", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "bulbs.cues.json" in err and "key 'fade_s'" in err and err.count("\n") == 1
    (tmp_path / "bulbs.cues.json").unlink()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        assert main(["serve", str(cfg), "--listen", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert f"cannot listen on 127.0.0.1:{port}" in err and err.count("\n") == 1
