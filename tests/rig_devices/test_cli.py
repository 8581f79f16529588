"""The commands end to end: `rig run` on the simulated rig, `rig apply` (dry run, errors),
and `rig sim` serving a config's rig on ptys for another process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rig.cli import main
from tests.support.servers import RigSim

ROOT = Path(__file__).resolve().parents[2]
STUDIO = str(ROOT / "configs" / "studio.toml")


def test_rig_run_studio_on_the_simulated_rig(capsys):
    assert main(["run", STUDIO, "--backend", "sim?speed=10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and set(out["lamps"]) == {"key", "fill", "back", "cyc"}
    for name, lamp in out["lamps"].items():
        assert lamp["state"] == "new cue", name
        assert lamp["reported"] == lamp["commanded"], name
        step = 1 / 255 if name == "cyc" else 1 / 65535  # cyc is 8-bit DMX, the rest 16-bit
        assert abs(lamp["reported_twin"]["level"] - lamp["commanded_twin"]["level"]) <= step
    key = out["lamps"]["key"]
    # key's node: cone at 100 steps/°, doors at 100 steps/° (patch in studio.toml)
    assert key["reported"]["cone"] == round(100 * key["commanded_twin"]["cone_deg"])
    for t in out["targets"].values():  # device resolution costs at most a few per cent
        assert t["lux_from_devices"] == pytest.approx(t["lux_planned"], rel=0.02)


def test_rig_run_prints_predicted_beside_device_reported(capsys):
    assert main(["run", STUDIO, "--backend", "sim?speed=10"]) == 0
    out = capsys.readouterr().out
    assert "device-reported" in out and "predicted lx" in out and "from device state lx" in out
    assert out.count("new cue") == 4


def test_apply_dry_run_prints_requests(tmp_path, capsys):
    s = tmp_path / "cue.json"
    s.write_text(json.dumps({"version": 1, "lamps": {"key": {"level": 0.5, "cone_deg": 20},
                                                     "cyc": {"level": 1.0}}}))
    assert main(["apply", str(s), "--config", STUDIO, "--dry-run"]) == 0
    out = capsys.readouterr().out
    # key: level 0.5 -> 32768; doors from the config -20/20/-18/15° -> -2000 (63536) ...;
    # cone 20° -> 2000; then fade 500, speed 6000, accel 30000 from [rig]
    assert ("modbus-rtu:/dev/ttyUSB0?baud=115200 unit 1 (key): FC16 write holding 0..8 = "
            "[32768, 63536, 2000, 63736, 1500, 2000, 500, 6000, 30000]") in out
    assert "dmx:/dev/ttyUSB1: Enttec label 6" in out and "ch 3..3 = [255] (cyc)" in out


@pytest.mark.parametrize("cue,code,words", [
    ({"key": {"level": 1.5}}, 2, "must be <= 1"),
    ({"key": {"cone_deg": 65}}, 2, "lamp 'key': key 'cone_deg': 65° needs 6500 steps"),
    ({"fill": {"cone_deg": 20}}, 2, "lamp 'fill': key 'cone': has no device for cone"),
    ({"key": {"level": 0.5}}, 1, "cannot open serial port /dev/ttyUSB0"),
])
def test_apply_errors_are_one_line(tmp_path, capsys, cue, code, words):
    s = tmp_path / "cue.json"
    s.write_text(json.dumps({"lamps": cue}))
    argv = ["apply", str(s), "--config", STUDIO, "--backend",
            "modbus-rtu:/dev/ttyUSB0-missing-here?baud=115200"] if code == 1 else \
        ["apply", str(s), "--config", STUDIO]
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("rig: error:")
    assert words.replace("/dev/ttyUSB0", "/dev/ttyUSB0-missing-here") in err


def test_rig_sim_serves_a_config_to_another_process():
    with RigSim(STUDIO, "modbus-rtu:pty", "dmx:pty", args=("--speed", "20")) as sim:
        lines = sim.announced
        assert lines[0].startswith("PTY /dev/")
        # lamp nodes 1 and 2, and the studio's four lux sensors (units 10-13) on the same line
        assert lines[1].startswith("RTU modbus-rtu:/dev/") and lines[1].endswith(
            "units [1, 2, 10, 11, 12, 13]")
        assert lines[2].startswith("DMX dmx:/dev/")
        rtu, dmx = sim.where["RTU"], sim.where["DMX"]
        run = subprocess.run([sys.executable, "-m", "rig.cli", "run", STUDIO, "--json",
                              "--backend", rtu, "--backend", dmx],
                             capture_output=True, text=True, timeout=60, cwd=ROOT)
        assert run.returncode == 0, run.stderr
        out = json.loads(run.stdout)
        assert out["success"] and out["lamps"]["key"]["device"].startswith(rtu + " unit 1")
        assert out["lamps"]["key"]["reported"] == out["lamps"]["key"]["commanded"]
