"""`rig run` compares the plan with the device-reported state at the plan's fidelity level."""

import json

import pytest

from rig.cli import main

CONFIG = """
[scene]
fidelity = "shadows"

[[scene.meshes]]
name = "block"                  # hides lamp A from target t1, and from nothing else
primitive = "box"
extents = [0.5, 0.5, 0.1]
translate = [0.0, 0.0, 1.5]
reflectance = 0.0

[[lamps]]
name = "A"
position = [0.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 1000.0
concentration = 0.0

[[lamps]]
name = "B"
position = [4.0, 0.0, 3.0]
aim = [0.0, 0.0, -1.0]
intensity_cd = 2000.0
concentration = 0.0

[[targets]]
name = "t1"
position = [0.0, 0.0, 0.0]
lux = 24.0

[[targets]]
name = "t2"
position = [-2.0, 0.0, 0.0]
lux = 41.0

[rig]
[[rig.lamps]]
lamp = "A"
bus = "dmx:/dev/ttyUSB1"
dmx = 1
bits = 16

[[rig.lamps]]
lamp = "B"
bus = "dmx:/dev/ttyUSB1"
dmx = 3
bits = 16
"""


def test_run_reports_device_state_at_the_plans_level(tmp_path, capsys):
    cfg = tmp_path / "rig.toml"
    cfg.write_text(CONFIG)
    assert main(["run", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    t = out["targets"]
    # hand-derived, E = I cos θ / d²: A is hidden from t1, so t1 gets B alone,
    # E_B(t1) = 2000 · (3/5) / 25 = 48 lx per unit output; E_A(t2) = 1000 · 3 / 13^1.5,
    # E_B(t2) = 2000 · 3 / 45^1.5. Both wishes are met exactly with outputs in (0, 1).
    e_b1 = 2000 * 0.6 / 25
    e_a1 = 1000 / 9  # A on t1 without the block (the direct model)
    e_a2, e_b2 = 1000 * 3 / 13 ** 1.5, 2000 * 3 / 45 ** 1.5
    b = 24.0 / e_b1
    a = (41.0 - e_b2 * b) / e_a2
    assert 0 < a < 1 and 0 < b < 1  # the wishes are reachable: the plan must meet them
    # what the program commanded: 16-bit DMX levels within one step of the exact outputs
    # (linear dimmers: level = output)
    sent = {n: out["lamps"][n]["commanded"]["level"] for n in ("A", "B")}
    assert abs(sent["A"] / 65535 - a) <= 1 / 65535 and abs(sent["B"] / 65535 - b) <= 1 / 65535
    assert out["lamps"]["A"]["state"] == out["lamps"]["B"]["state"] == "new cue"
    got = {n: out["lamps"][n]["reported"]["level"] / 65535 for n in ("A", "B")}
    assert got == {n: sent[n] / 65535 for n in sent}  # the simulated dimmers hold the cue
    # the device-state column is the shadows model at the reported levels, by hand
    assert t["t1"]["lux_from_devices"] == pytest.approx(e_b1 * got["B"], rel=1e-9)
    assert t["t2"]["lux_from_devices"] == pytest.approx(e_a2 * got["A"] + e_b2 * got["B"],
                                                        rel=1e-9)
    assert t["t1"]["lux_planned"] == pytest.approx(24.0, abs=e_b1 / 65535)
    assert t["t2"]["lux_planned"] == pytest.approx(41.0, abs=(e_a2 + e_b2) / 65535)
    for name in ("t1", "t2"):  # the same model on both sides: no phantom difference
        assert t[name]["lux_from_devices"] == pytest.approx(t[name]["lux_planned"], rel=1e-9)
    # the direct model would have put A's unshadowed light on t1: far from what was reported
    direct_t1 = e_b1 * got["B"] + e_a1 * got["A"]
    assert direct_t1 - t["t1"]["lux_from_devices"] > 50.0
