"""`--backend BUS=URL` replaces one bus of the patch, `--backend URL` every bus of its kind:
configs/studio.toml has a Modbus RTU line (key, back, the sensors) and a DMX line (fill,
cyc); here one of them is simulated in process and the other served by `rig sim` on a
pseudo-terminal, or each is pointed at its own pty."""

from __future__ import annotations

import json
import urllib.request

import pytest

from rig.backends import parse_backend
from rig.cli import main
from tests.support.servers import RigSim

from .test_cli import STUDIO

RTU_BUS = "modbus-rtu:/dev/ttyUSB0?baud=115200"  # the patch's buses in studio.toml
DMX_BUS = "dmx:/dev/ttyUSB1"
# key at level 0.25: round(0.25 · 65535) = 16384; fill (16-bit DMX at channel 1) at 0.8:
# 0.8 · 65535 = 52428 = 204 · 256 + 204
KEY_WORD, FILL_BYTES = 16384, [204, 204]


@pytest.fixture(scope="module")
def ptys():
    with RigSim(STUDIO, "modbus-rtu:pty", "dmx:pty", args=("--control", "127.0.0.1:0")) as sim:
        yield sim


def units(sim):
    with urllib.request.urlopen(sim.where["CONTROL"] + "/units", timeout=30) as r:
        return json.loads(r.read())


def apply(tmp_path, capsys, *backends: str) -> dict:
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"version": 1, "lamps": {"key": {"level": 0.25},
                                                       "fill": {"level": 0.8}}}))
    argv = ["apply", str(cue), "--config", STUDIO, "--json"]
    for b in backends:
        argv += ["--backend", b]
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_each_bus_pointed_at_its_own_port(ptys, tmp_path, capsys):
    rtu, dmx = ptys.where["RTU"], ptys.where["DMX"]
    out = apply(tmp_path, capsys, f"{RTU_BUS}={rtu}", f"{DMX_BUS}={dmx}")
    assert out["lamps"]["key"]["device"] == f"{rtu} unit 1"
    assert out["lamps"]["fill"]["device"] == f"{dmx} dmx 1"
    got = units(ptys)
    assert got["units"]["1"]["state"]["level"] == KEY_WORD  # what the node on the pty holds
    assert got["dmx"][0]["channels"][:2] == FILL_BYTES      # what the DMX receiver got


def test_one_bus_simulated_the_other_on_a_pty_whatever_the_order(ptys, tmp_path, capsys):
    rtu = ptys.where["RTU"]
    # BUS without its ?options; given before the plain `sim`, it still wins for its bus
    out = apply(tmp_path, capsys, f"modbus-rtu:/dev/ttyUSB0={rtu}", "sim?speed=50")
    assert out["success"]
    assert out["lamps"]["key"]["device"] == f"{rtu} unit 1"
    assert out["lamps"]["fill"]["device"] == "sim?speed=50 dmx 1"
    assert out["lamps"]["fill"]["reported"]["level"] == 52428
    assert units(ptys)["units"]["1"]["state"]["level"] == KEY_WORD


@pytest.mark.parametrize("value,words", [
    ("dmx:/dev/ttyUSB9=sim", ["names no bus of the patch", RTU_BUS, DMX_BUS]),
    (f"{DMX_BUS}=modbus-tcp:127.0.0.1:5020", ["carries DMX", "cannot"]),
    (f"{DMX_BUS}=bogus:x", ["unknown backend 'bogus'"]),
])
def test_a_bad_bus_is_one_line_and_nothing_sent(tmp_path, capsys, value, words):
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"version": 1, "lamps": {"key": {"level": 0.25}}}))
    assert main(["apply", str(cue), "--config", STUDIO, "--backend", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--backend" in err and value in err, err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("text,bus,url", [
    ("sim", None, "sim"),
    ("sim?speed=10", None, "sim?speed=10"),
    ("sacn:127.0.0.1?universe=1&priority=100", None, "sacn:127.0.0.1?universe=1&priority=100"),
    ("sacn:127.0.0.1?name=sim", None, "sacn:127.0.0.1?name=sim"),  # a source named "sim"
    (f"{RTU_BUS}=sim", RTU_BUS, "sim"),
    (f"{DMX_BUS}=sim?speed=10", DMX_BUS, "sim?speed=10"),
    (f"{RTU_BUS}=modbus-tcp:127.0.0.1:5020", RTU_BUS, "modbus-tcp:127.0.0.1:5020"),
])
def test_the_two_forms_told_apart(text, bus, url):
    got_bus, got = parse_backend(text)
    assert (got_bus, got.text) == (bus, url)


@pytest.mark.parametrize("argv", [
    ["run", STUDIO], ["calibrate", STUDIO, "--measure", "--json"],
    ["serve", STUDIO, "--listen", "127.0.0.1:0"]])
def test_every_command_with_backend_refuses_an_unknown_bus(capsys, argv):
    assert main([*argv, "--backend", "sim", "--backend", "dmx:/dev/ttyUSB9=sim"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "names no bus of the patch" in err and DMX_BUS in err
