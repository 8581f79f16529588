"""The OFL profile loader and `rig fixtures import`, against the shipped profiles (expected
layouts read off the JSON by hand) and broken copies (one-line errors)."""

from __future__ import annotations

import json

import pytest

from rig.errors import ConfigError
from rig.ofl import load_profile
from tests.netdmx.conftest import OFL


def test_robin_mode_3rd_layout():
    p = load_profile(OFL / "robe-robin-ledwash-600.json")
    slots = p.layout("3rd")
    got = [(s.channel.name, s.offset, s.width, s.default) for s in slots]
    # Pan+fine, Tilt+fine (defaults 32767 at 16 bits), then 8-bit channels; template
    # channels "Red All Zones" expanded from "Red $pixelKey" over the pixel group
    assert got == [("Pan", 0, 2, 32767), ("Tilt", 2, 2, 32767), ("Pan/Tilt Speed", 4, 1, 0),
                   ("Special Functions", 5, 1, 0), ("Red All Zones", 6, 1, 0),
                   ("Green All Zones", 7, 1, 0), ("Blue All Zones", 8, 1, 0),
                   ("White All Zones", 9, 1, 0), ("CTC", 10, 1, 0),
                   ("Virtual Color Wheel", 11, 1, 0), ("Zoom", 12, 1, 0),
                   ("Shutter / Strobe", 13, 1, 255), ("Dimmer", 14, 1, 0)]
    assert p.lens_deg == (15.0, 63.0) and p.lumens == 4820.0
    assert slots[0].channel.angles == (0.0, 450.0) and slots[10].channel.angles == (15.0, 63.0)
    # 16-bit Pan default in an 8-bit-only use would be the top byte: 32767 >> 8 = 127
    assert p.footprint("1st") == 6 + 36 * 8 + 7


def test_l7c_dimmer_is_8bit_by_resolution_and_16bit_colour():
    p = load_profile(OFL / "arri-l7-c.json")
    slots = {s.channel.name: s for s in p.layout("P09: RGBW 16bit")}
    assert slots["Dimmer"].width == 2 and slots["Red"].width == 2 and slots["Red"].offset == 2
    # Dimmer's dmxValueResolution is 8bit: its range at 16 bits is 0..65280 (255 << 8)
    assert slots["Dimmer"].range() == (0, 65280) and slots["Red"].range() == (0, 65535)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["modes"][0]["channels"].append("Nope"), "mode 'P01.*unknown channel 'Nope'"),
    (lambda d: d["availableChannels"]["Red"].update(defaultValue=70000),
     "channel 'Red': key 'defaultValue': must be an integer 0..65535"),
    (lambda d: d.pop("modes"), "key 'modes'"),
    (lambda d: d["availableChannels"]["Hue"].pop("capability"), "channel 'Hue'.*capability"),
])
def test_bad_profiles_one_line(tmp_path, edit, match):
    d = json.loads((OFL / "arri-l7-c.json").read_text())
    edit(d)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=match) as ei:
        load_profile(f)
    assert str(f) in str(ei.value) and "\n" not in str(ei.value)


def test_fixtures_import_cli(tmp_path, capsys):
    from rig.cli import main

    assert main(["fixtures", "import", str(OFL)]) == 0
    ok = capsys.readouterr()
    assert "Pan (Pan → pan_deg 0..450°, 16-bit)" in ok.out
    # cone_deg is the half-angle: the profile's 15..63° zoom (full angles) is 7.5..31.5°
    assert "Zoom (Zoom → cone_deg 7.5..31.5° (zoom 15..63° full angle)" in ok.out
    assert "Shutter / Strobe (ShutterStrobe/EffectSpeed: held at its default 255)" in ok.out
    assert "4 profile(s) read, 0 bad" in ok.err
    (tmp_path / "x.json").write_text("{not json")
    assert main(["fixtures", "import", str(tmp_path)]) == 2
    bad = capsys.readouterr()
    assert "Traceback" not in bad.err and "x.json: is not JSON" in bad.err


def test_patch_errors_name_file_lamp_and_key(tmp_path):
    from rig.config import load_config
    from tests.netdmx.conftest import write_config

    path = write_config(tmp_path, "sacn:127.0.0.1?universe=1", "artnet:127.0.0.1?universe=0")
    text = path.read_text()
    for old, new, match in [
        ('mode = "3rd"', 'mode = "7th"', r"lamp 'wash': key 'mode': '7th' is not a mode"),
        ("robe-robin-ledwash-600.json", "nope.json", r"lamp 'wash': key 'fixture': no fixture"),
        ('mode = "P04: RGBW 8bit"', 'mode = "P04: RGBW 8bit"\nyoke = { axis = [0, 0, 1] }',
         r"lamp 'fresnel': key 'yoke': the mode has no Pan and Tilt"),
        ("universe=1", "universe=0", r"key 'bus': option 'universe' must be in 1..63999"),
    ]:
        path.write_text(text.replace(old, new, 1))
        with pytest.raises(ConfigError, match=match) as ei:
            load_config(path)
        assert str(path) in str(ei.value)


def _rgbalu(tmp_path):
    """An RGB + Amber + Lime + UV par (OFL ColorIntensity colour names, 8-bit)."""
    chans = {"Dimmer": {"capability": {"type": "Intensity"}}}
    for c, default in (("Red", 0), ("Green", 0), ("Blue", 0), ("Amber", 0), ("Lime", "10%"),
                       ("UV", 0)):
        chans[c] = {"defaultValue": default,
                    "capability": {"type": "ColorIntensity", "color": c}}
    prof = {"name": "RGBALU Par", "categories": ["Color Changer"],
            "meta": {"authors": ["test"], "createDate": "2026-12-21",
                     "lastModifyDate": "2026-12-21"},
            "availableChannels": chans,
            "modes": [{"name": "7ch", "channels": list(chans)}]}
    (tmp_path / "par.json").write_text(json.dumps(prof))
    return tmp_path / "par.json"


def test_amber_lime_uv_are_held_at_defaults_and_listed(tmp_path, capsys):
    """The twin mixes Red, Green, Blue (and White) only: OFL names an emitter's colour but
    not its spectrum, so an amber or lime LED's share of the twin's RGB is unknown (and UV
    lies outside V(λ)). They are held at the profile's defaults, said so by `rig fixtures
    import` and listed in `rig apply --dry-run`. By hand: colour (1, 0.5, 0.25) without a
    White emitter → R 255, G 127.5 → 128, B 63.75 → 64; level 0.5 → 128; Amber 0, Lime
    10% of 255 = 25.5 → 26 (OFL's percent default), UV 0."""
    from rig.cli import main
    from rig.config import load_config

    par = _rgbalu(tmp_path)
    assert main(["fixtures", "import", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for c in ("Amber", "Lime", "UV"):
        assert f"colour '{c}' is not one the twin mixes" in out
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f"""
[[lamps]]
name = "par"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
color = [1.0, 0.5, 0.25]
level = 0.5

[rig]
[[rig.lamps]]
lamp = "par"
bus = "sim"
dmx = 1
fixture = "{par.name}"
mode = "7ch"
""")
    load_config(cfg)
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"lamps": {"par": {"level": 0.5}}}))
    assert main(["apply", str(cue), "--config", str(cfg), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "ch 1..7 = [128, 255, 128, 64, 0, 26, 0]" in out
    assert out.count("held at the profile's defaults: Amber = 0, Lime = 26, UV = 0") == 1
