"""`rig apply A B` (HTP/LTP), `rig apply --blackout`, the park, and the motors' wait, end to
end over sACN to loopback, decoded by the `sacn` library; slot values derived by hand.

One sACN universe: wash (Robe Robin 600 LEDWash, mode "3rd", 15 slots at 1) and fresnel
(ARRI L7-C "P04: RGBW 8bit", 5 slots at 16: Dimmer, R, G, B, W). Both have colour
(1, 0.5, 0.25): R, G, B, W = 191, 64, 0, 64 (see test_outputs.py).

By hand (Robin: Pan 0..450° and Tilt 0..300° over 0..65535, Zoom 15..63° full angle over
0..255, home pan 225°, tilt 150°, yoke axis (0, 0, -1), zero (1, 0, 0)):
- AIM_45 = 30° off the axis at pan +45° → pan 270° (0.6 → 39321 = 153, 153), tilt 180°
  (0.6 → 153, 153);
- AIM_0 = 30° off the axis towards +x (pan 225°: 0.5 · 65535 = 32767.5 → 32768 = 128, 0;
  tilt 180° → 153, 153);
- cone 20° → 40° full → 25/48 · 255 = 132.8 → 133; cone 12° → 24° → 9/48 · 255 = 47.8 → 48;
- level 0.8 → 204, 0.4 → 102, 0.6 → 153.
"""

from __future__ import annotations

import json
import math

import pytest

from rig.cli import main
from rig.config import load_config
from rig.settings import parse_settings
from tests.netdmx.conftest import capture, drain, write_config
from tests.netdmx.test_outputs import sacn_data

sacn = pytest.importorskip("sacn")

C30, S30, R2 = math.cos(math.radians(30)), 0.5, math.sqrt(0.5)
AIM_45 = [S30 * R2, -S30 * R2, -C30]
AIM_0 = [S30, 0.0, -C30]
COLOUR = [191, 64, 0, 64]


def _config(tmp_path, port, wash="", fresnel=""):
    """Wash and fresnel on one sACN universe (fresnel at 16); ``wash``, ``fresnel``: more
    keys of their [[rig.lamps]] tables."""
    url = f"sacn:127.0.0.1:{port}?universe=9"
    path = write_config(tmp_path, url, url)
    text = path.read_text().replace('mode = "3rd"\n', f'mode = "3rd"\n{wash}\n')
    text = text.replace('dmx = 1\nfixture = "ofl/arri-l7-c.json"',
                        f'dmx = 16\nfixture = "ofl/arri-l7-c.json"\n{fresnel}')
    path.write_text(text)
    return path


def _cue(tmp_path, name, lamps):
    f = tmp_path / f"{name}.json"
    f.write_text(json.dumps({"lamps": lamps}))
    return str(f)


def _rig(args, rx):
    """rig apply ARGS; the first data packet sent, as the sacn library decodes it."""
    assert main(["apply", *args]) == 0
    pkts = [sacn.DataPacket.make_data_packet(p) for p in sacn_data(drain(rx))]
    assert pkts and pkts[0].universe == 9 and not pkts[0].option_StreamTerminated
    return list(pkts[0].dmxData[:20]), len(pkts)


def test_two_cues_merge_htp_ltp_then_blackout_keeps_the_rest(tmp_path, ports, capsys):
    rx = capture(ports[0])
    cfg = str(_config(tmp_path, ports[0], fresnel='park = { "Dimmer" = 100 }'))
    a = _cue(tmp_path, "a", {"wash": {"level": 0.8, "cone_deg": 20.0, "aim": AIM_45},
                             "fresnel": {"level": 0.8}})
    b = _cue(tmp_path, "b", {"wash": {"level": 0.4, "cone_deg": 12.0},
                             "fresnel": {"level": 0.2}})
    try:
        ab, _ = _rig([a, b, "--config", cfg, "--no-wait"], rx)
        ba, _ = _rig([b, a, "--config", cfg, "--no-wait"], rx)
        dark, _ = _rig(["--config", cfg, "--blackout", "--no-wait"], rx)
    finally:
        rx.close()
    # wash: level HTP 0.8 (204) in both orders; aim only in A; zoom the later cue's.
    # fresnel: parked Dimmer 100 merges HTP with the cues' 0.8 (204): 204.
    wash = [153, 153, 153, 153, 0, 0, *COLOUR, 0, 0]
    assert ab[:15] == wash + [48, 255, 204] and ab[15:20] == [204, *COLOUR]
    assert ba[:15] == wash + [133, 255, 204] and ba[15:20] == [204, *COLOUR]
    # blackout: every intensity slot 0 (the parked one too), the rest as last sent (BA)
    assert dark[:15] == wash + [133, 255, 0] and dark[15:20] == [0, *COLOUR]
    out = capsys.readouterr().out
    assert "DMX has no read-back" in out


PARKS = ('park = { "Zoom" = 200, "Shutter / Strobe" = 20 }',
         'park = { "Dimmer" = 100, "Red" = 30 }')


@pytest.mark.parametrize("mode", ["merge", "hold"])
def test_park_merges_htp_ltp_or_holds_and_blackout_keeps_the_rest(tmp_path, ports, mode):
    """The patch parks the wash's Zoom at 200 and Shutter / Strobe at 20, the fresnel's
    Dimmer at 100 and Red at 30; "merge" (the default, issue 16) or park_mode = "hold".

    By hand (slots: wash 1..15 = Pan, Pan fine, Tilt, Tilt fine, Pan/Tilt Speed, Special,
    R, G, B, W, CTC, Virtual Color Wheel, Zoom, Shutter / Strobe, Dimmer; fresnel 16..20 =
    Dimmer, R, G, B, W). No cue sets an aim: pan 225°, tilt 150° (the homes) → 128, 0, 128, 0.
    - "bright": wash level 0.8 → 204, cone 20° → 133 (a field the cue sets: the cue's 133
      in merge, LTP; the park's 200 in hold); fresnel level 0.8 → 204 (HTP with 100: 204
      in merge; 100 in hold).
    - "dim": wash level 0.6 → 153, no cone (the park's 200 in both); fresnel level 0.2 →
      51 (HTP: 100 in merge; 100 in hold).
    - Shutter 20 and Red 30 (no cue sets them) stay in both; the fresnel's G, B, W are its
      colour's 64, 0, 64 (see the module).
    - blackout after "bright": both Dimmers 0, every other slot as "bright" sent it.
    """
    rx = capture(ports[0])
    pm = f'\npark_mode = "{mode}"' if mode == "hold" else ""
    cfg = str(_config(tmp_path, ports[0], wash=PARKS[0] + pm, fresnel=PARKS[1] + pm))
    bright = _cue(tmp_path, "bright", {"wash": {"level": 0.8, "cone_deg": 20.0},
                                       "fresnel": {"level": 0.8}})
    dim = _cue(tmp_path, "dim", {"wash": {"level": 0.6}, "fresnel": {"level": 0.2}})
    try:
        got_dim, _ = _rig([dim, "--config", cfg, "--no-wait"], rx)
        got_bright, _ = _rig([bright, "--config", cfg, "--no-wait"], rx)
        dark, _ = _rig(["--config", cfg, "--blackout", "--no-wait"], rx)
    finally:
        rx.close()
    head, fres = [128, 0, 128, 0, 0, 0, *COLOUR, 0, 0], [30, 64, 0, 64]
    zoom, dimmer = (133, 204) if mode == "merge" else (200, 100)
    assert got_bright[:15] == head + [zoom, 20, 204]
    assert got_bright[15:20] == [dimmer, *fres]
    assert got_dim[:15] == head + [200, 20, 153]
    assert got_dim[15:20] == [100, *fres]
    assert dark[:15] == head + [zoom, 20, 0] and dark[15:20] == [0, *fres]


@pytest.mark.parametrize(("extra", "needle"), [
    ('park = { "Dimmer" = 100 }\npark_mode = "freeze"', "must be one of merge, hold; got 'freeze'"),
    ("park_mode = 1", "must be a string"),
])
def test_bad_park_mode_is_one_line_naming_file_lamp_key(tmp_path, ports, capsys, extra,
                                                         needle):
    cfg = _config(tmp_path, ports[0], fresnel=extra)
    assert main(["apply", "--config", str(cfg), "--blackout", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(cfg) in err and "fresnel" in err and "park_mode" in err and needle in err


def test_blackout_dry_run_and_bad_arguments(tmp_path, ports, capsys):
    cfg = str(_config(tmp_path, ports[0]))
    assert main(["apply", "--config", cfg, "--blackout", "--dry-run"]) == 0
    out = capsys.readouterr().out
    # nothing sent before: the configured state (wash level 0.5 → 128) with dimmers at 0
    assert "ch 1..15 = [128, 0, 128, 0, 0, 0, 191, 64, 0, 64, 0, 0, 255, 255, 0]" in out
    assert "ch 16..20 = [0, 191, 64, 0, 64]" in out
    a = _cue(tmp_path, "a", {"wash": {"level": 0.8}})
    assert main(["apply", a, "--config", cfg, "--blackout"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--blackout" in err and "Traceback" not in err


def test_apply_waits_the_estimated_pan_travel(tmp_path, ports, capsys):
    """Pan 225° → 270° at 90°/s: 0.5 s by hand (tilt 180° → 180°, zoom unchanged)."""
    rx = capture(ports[0])
    slew = "slew = { pan_deg_s = 90.0, tilt_deg_s = 600.0, zoom_s = 0.1 }"
    cfg = str(_config(tmp_path, ports[0], wash=slew))
    start = _cue(tmp_path, "start", {"wash": {"level": 0.6, "cone_deg": 20.0, "aim": AIM_0}})
    move = _cue(tmp_path, "move", {"wash": {"level": 0.6, "cone_deg": 20.0, "aim": AIM_45}})
    try:
        first, _ = _rig([start, "--config", cfg, "--no-wait"], rx)
        capsys.readouterr()
        got, _ = _rig([move, "--config", cfg, "--json"], rx)
    finally:
        rx.close()
    assert first[:4] == [128, 0, 153, 153]
    assert got[:4] == [153, 153, 153, 153] and got[14] == 153
    res = json.loads(capsys.readouterr().out)
    assert res["elapsed_s"] >= 0.5
    note = " ".join(res["notes"])
    assert "travel time estimated from the slew rates" in note and "wash 0.50 s" in note


def test_in_process_sim_moves_and_reports_the_position_reached(tmp_path, ports, capsys):
    """Under --backend sim the fixture starts at the configured aim (pan 225°, tilt 150°,
    straight down) and slews to pan 270° (45° at 90°/s: 0.5 s), tilt 180° (30° at 600°/s);
    apply waits for it and reports where it got to."""
    slew = "slew = { pan_deg_s = 90.0, tilt_deg_s = 600.0, zoom_s = 0.1 }"
    cfg = str(_config(tmp_path, ports[0], wash=slew))
    move = _cue(tmp_path, "move", {"wash": {"aim": AIM_45}})
    assert main(["apply", move, "--config", cfg, "--backend", "sim", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    rep = res["lamps"]["wash"]["reported_twin"]
    assert res["elapsed_s"] >= 0.5
    assert rep["pan_deg"] == pytest.approx(270.0, abs=1e-6)
    assert rep["tilt_deg"] == pytest.approx(180.0, abs=1e-6)
    assert rep["aim"] == pytest.approx(AIM_45, abs=1e-4)
    assert any("where their motors are" in n for n in res["notes"])


def test_blackout_keeps_modbus_motors_where_the_nodes_have_them():
    """configs/studio.toml on the in-process sim: a cue takes the back light's cone to 12°
    (100 steps/°: 1200 steps; configured 18° = 1800); the blackout then commands level 0
    and the cone the node reports (1200), not the configured one."""
    from pathlib import Path

    from rig.apply import Options, apply_blackout, apply_settings

    cfg = load_config(Path(__file__).resolve().parents[2] / "configs" / "studio.toml")
    opt = Options(backends=("sim",))
    cue = parse_settings({"lamps": {"back": {"level": 0.9, "cone_deg": 12.0}}}, "<cue>",
                         cfg.scene)
    assert apply_settings(cfg.patch, cfg.scene, cue, opt).success
    res = apply_blackout(cfg.patch, cfg.scene, opt)
    assert res.success, res.message
    back = res.lamps["back"]
    assert back.commanded["level"] == 0 and back.commanded["cone"] == 1200
    assert back.reported["level"] == 0 and back.reported["cone"] == 1200
    assert res.lamps["key"].reported["level"] == 0
