"""`rig serve` driving the lamp-node firmware (firmware/build/lampnode-sim: the real
firmware core on a pseudo-terminal, Modbus RTU at 115200 baud), through the API and in
the browser: the device levels shown are what the firmware reports, and a stalled motor
is in the log."""

from __future__ import annotations

import signal
import subprocess

import pytest

from tests.console.serving import Server
from tests.console.test_browser import TIMEOUT_MS, chromium_path, shows
from tests.firmware.lampnode_hil import SIM, missing

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one node, one server
pytestmark = pytest.mark.xdist_group("console.test_firmware")

FULL = 65535

CONFIG = """
[scene]
ambient_lux = 10.0

[[lamps]]
name = "key"
position = [2.0, -2.0, 3.0]
aim_at = [0.0, 0.0, 1.5]
intensity_cd = 10000.0
concentration = 10.0
cone_deg = 25.0
doors_deg = {{ x_min = -20.0, x_max = 20.0, y_min = -18.0, y_max = 15.0 }}
level = 0.8

[[lamps]]
name = "back"
position = [0.0, 3.0, 3.5]
aim_at = [0.0, 0.0, 1.7]
intensity_cd = 6000.0
concentration = 20.0
level = 0.7

[[targets]]
name = "face"
position = [0.0, 0.0, 1.6]
normal = [0.0, -1.0, 0.0]
lux = 500.0

[rig]
motor_speed = 20000
motor_accel = 60000
timeout_s = 10.0

[[rig.lamps]]
lamp = "key"
bus = "modbus-rtu:{pty}?baud=115200"
unit = 1
doors = {{ steps_per_deg = 100.0, offset = 0, min = -9000, max = 9000 }}
cone = {{ steps_per_deg = 100.0, offset = 0, min = 0, max = 6000 }}

[[rig.lamps]]
lamp = "back"
bus = "modbus-rtu:{pty}?baud=115200"
unit = 2
"""


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    why = missing("host")
    if why:
        pytest.skip(why)
    tmp = tmp_path_factory.mktemp("console-firmware")
    node = subprocess.Popen([str(SIM), "--unit", "1", "--unit", "2", "--baud", "115200",
                             "--stall", "cone"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = node.stdout.readline().split()
        assert line and line[0] == "PTY", line
        cfg = tmp / "firmware.toml"
        cfg.write_text(CONFIG.format(pty=line[1]))
        server = Server([str(cfg), "--backend", "config"], tmp)
        yield server
        code, out, err = server.stop(signal.SIGTERM)  # what a service manager sends
        assert code == 0 and "stopped (SIGTERM); the rig keeps its last committed state: " \
            "back level 0.1500" in out, (out, err)
        assert "Traceback" not in err
    finally:
        node.terminate()
        node.wait(10)


def level_of(s, lamp):
    r = s["lamps"][lamp]["reported"]
    return None if r is None else r["level"]


def test_faders_reach_the_firmware(served):
    s = served.state()
    assert s["lamps"]["key"]["online"] is True and s["lamps"]["back"]["online"] is True
    served.ok("POST", "/api/lamps/key", {"level": 0.42})
    served.ok("POST", "/api/lamps/back", {"level": 0.1})
    served.wait(lambda s: level_of(s, "key") == pytest.approx(round(0.42 * FULL) / FULL,
                                                              abs=1e-12)
                and level_of(s, "back") == pytest.approx(round(0.1 * FULL) / FULL, abs=1e-12),
                "the firmware's levels")
    for v in (0.11, 0.12, 0.13, 0.14, 0.15):  # a quick drag: the last value wins
        served.ok("POST", "/api/lamps/back", {"level": v})
    served.wait(lambda s: level_of(s, "back") == pytest.approx(round(0.15 * FULL) / FULL,
                                                               abs=1e-12), "the drag's end")
    served.ok("POST", "/api/lamps/key", {"doors_deg": {"x_min": -10.0}})
    served.wait(lambda s: s["lamps"]["key"]["reported"]["doors_deg"]["x_min"] == -10.0,
                "the door motor at -10°")


def test_a_stalled_motor_is_a_fault_in_the_log(served):
    served.ok("POST", "/api/lamps/key", {"cone_deg": 40.0})  # the firmware's cone is stalled
    s = served.wait(lambda s: "stall_cone" in s["lamps"]["key"]["reported"]["faults"],
                    "the stall reported")
    assert s["lamps"]["key"]["reported"]["cone_deg"] != 40.0
    # The bus worker logs a poll's new faults before it reports the poll to the state, so
    # the state never shows a fault the log does not hold yet: one read (it once reported
    # first, and a read at that moment missed the entry).
    log = served.ok("GET", "/api/log")["entries"]
    assert any(e["kind"] == "fault" and "stall_cone" in e["message"] for e in log), log


def test_the_page_shows_what_the_firmware_reports(served):
    if chromium_path() is None:
        pytest.skip("no chromium (scripts/test installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        page = browser.new_page()
        page.set_default_timeout(TIMEOUT_MS)
        page.goto(served.url + "/")
        page.wait_for_selector("#conn.ok")
        page.locator("#lamp-key input.level").fill("0.65")
        shows(page, "#lamp-key .reported", "device 0.650")
        assert "online" in page.inner_text("#lamp-key .reported")
        browser.close()
    assert level_of(served.state(), "key") == pytest.approx(round(0.65 * FULL) / FULL,
                                                            abs=1e-12)
