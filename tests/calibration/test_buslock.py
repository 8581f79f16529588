"""A light sensor on the lamps' RTU line, on a pseudo-terminal: the sensor reads go through
the per-bus lock and the lamps' handle, so a sensor read and another controller's apply
cannot come between each other."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from rig.buslock import BusBusy, bus_locks
from rig.bussession import is_shared, shared_bus
from rig.config import load_config
from rig.measure import apply_state, rig_session
from rig.sensors import SensorBuses, sensors_of
from rig.sim.node import LampNode
from rig.sim.rtu import PtyRtuServer
from rig.sim.sensor import SensorNode
from tests.rig_devices.conftest import LAMPS, node_patch
from twin.scene import LampSetting

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _locks(tmp_path, monkeypatch):
    monkeypatch.setenv("LAMPRIG_LOCK_DIR", str(tmp_path / "locks"))
    monkeypatch.setenv("LAMPRIG_STATE_DIR", str(tmp_path / "state"))


@pytest.fixture
def line():
    nodes = {1: LampNode(1, time_scale=20.0), 2: LampNode(2, time_scale=20.0),
             10: SensorNode(10, lambda: 321.5, 20000.0)}
    with PtyRtuServer(nodes, baud=115200) as srv:
        yield srv, nodes


def _config(tmp_path, url):
    sensor = f"""
[[rig.sensors]]
name = "face"
target = "face"
bus = "{url}"
unit = 10
class = "B"
max_lux = 20000.0
"""
    p = tmp_path / "rig.toml"
    p.write_text(LAMPS + node_patch(url) + sensor, encoding="utf-8")
    return load_config(p)


def _seen(nodes):
    return {u: n.faults.requests_seen for u, n in nodes.items()}


def test_a_session_shares_one_handle_and_refuses_another_process(tmp_path, line):
    srv, nodes = line
    url = f"modbus-rtu:{srv.path}?baud=115200"
    cfg = _config(tmp_path, url)
    sensors = sensors_of(cfg)
    cue = tmp_path / "cue.json"
    cue.write_text(json.dumps({"lamps": {"key": {"level": 1.0}}}), encoding="utf-8")
    with rig_session(cfg.patch, sensors, (), "rig calibrate --measure"), \
            SensorBuses(sensors) as buses:
        handle = shared_bus(url, "modbus")
        assert buses.of["face"] is handle and is_shared(handle)  # the lamps' handle
        assert apply_state(cfg.patch, cfg.scene, {"key": LampSetting(level=0.5)}, ()).success
        r = buses.read(sensors[0])
        assert r.ok and r.lux == pytest.approx(321.5)
        assert nodes[1].state()["level_target"] == 32768
        before = _seen(nodes)
        b = subprocess.run([sys.executable, "-m", "rig.cli", "apply", str(cue), "--config",
                            cfg.path], capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert _seen(nodes) == before  # the other controller sent nothing
        err = b.stderr.strip()
        assert b.returncode == 1 and err.count("\n") == 0 and "Traceback" not in err
        assert err.startswith(f"rig: error: bus '{url}' is in use by another controller "
                              f"(pid {os.getpid()} on ")
        assert ", rig calibrate --measure, since " in err and err.endswith("nothing was sent")
        # the session's own next cue and read still go through, after the refusal
        assert apply_state(cfg.patch, cfg.scene, {"key": LampSetting(level=0.25)}, ()).success
        assert buses.read(sensors[0]).ok
    assert handle.client.socket is None or not handle.client.is_active()  # closed with it
    b = subprocess.run([sys.executable, "-m", "rig.cli", "apply", str(cue), "--config",
                        cfg.path], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert b.returncode == 0, b.stderr  # once the session is over, the next one may go
    assert nodes[1].state()["level_target"] == 65535


def test_a_sensor_read_during_another_threads_apply_is_refused(tmp_path, line):
    """Another thread's apply holds the line (the lock an apply takes): a sensor read on it
    is refused at once, nothing sent, and reads again once the apply is over."""
    srv, nodes = line
    url = f"modbus-rtu:{srv.path}?baud=115200"
    cfg = _config(tmp_path, url)
    sensors = sensors_of(cfg)
    held, done = threading.Event(), threading.Event()

    def other_apply():
        with bus_locks([url], "rig apply"):
            held.set()
            done.wait(120)

    t = threading.Thread(target=other_apply)
    t.start()
    try:
        assert held.wait(60)
        with pytest.raises(BusBusy) as e, SensorBuses(sensors):
            pass
        assert "is in use by another controller" in str(e.value)
        assert ", rig apply, since " in str(e.value)
        assert nodes[10].faults.requests_seen == 0
    finally:
        done.set()
        t.join(60)
    with SensorBuses(sensors) as buses:
        assert buses.read(sensors[0]).ok
    assert nodes[10].faults.requests_seen == 1


def test_a_sensor_read_inside_its_own_threads_bus_lock_goes_through(tmp_path, line):
    """A controller that holds a line's lock (the console's poll) reads its sensors on it."""
    srv, nodes = line
    url = f"modbus-rtu:{srv.path}?baud=115200"
    sensors = sensors_of(_config(tmp_path, url))
    with bus_locks([url], "rig serve"):
        with SensorBuses(sensors) as buses:
            r = buses.read(sensors[0])
            assert r.ok, r.problem
        with pytest.raises(BusBusy):  # still one lock: a second plain holder is refused
            with bus_locks([url]):
                pass
