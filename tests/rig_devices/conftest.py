"""Fixtures for the rig-controller tests: simulated nodes on a pty (RTU), the TCP simulator
(our MBAP framing), a simulated DMX widget, and small configs patched onto them."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from rig.config import load_config
from rig.devices.sim import reset_sim
from rig.sim.dmx import PtyDmxWidget
from rig.sim.node import LampNode
from rig.sim.rtu import PtyRtuServer
from rig.sim.tcp import TcpNodeServer

SPEED = 20.0  # simulated seconds per wall second: moves of a few thousand steps take ~0.1 s

LAMPS = """
[[lamps]]
name = "key"
position = [2.0, -2.0, 3.0]
aim_at = [0.0, 0.0, 1.5]
intensity_cd = 10000.0
concentration = 10.0
cone_deg = 25.0
doors_deg = { x_min = -20.0, x_max = 20.0, y_min = -18.0, y_max = 15.0 }
level = 0.8

[[lamps]]
name = "back"
position = [0.0, 3.0, 3.5]
aim_at = [0.0, 0.0, 1.7]
intensity_cd = 6000.0
concentration = 20.0
cone_deg = 18.0
level = 0.7

[[targets]]
name = "face"
position = [0.0, 0.0, 1.6]
normal = [0.0, -1.0, 0.0]
lux = 500.0
"""


def node_patch(bus: str, kind: str = "modbus", extra: str = "") -> str:
    """[rig] text patching key (unit 1 / dmx 1) and back (unit 2 / dmx 5) onto ``bus``."""
    head = f"""
    [rig]
    fade_ms = 200
    motor_speed = 20000
    motor_accel = 60000
    timeout_s = 5.0
    retries = 3
    backoff_s = 0.01
    {extra}
    """
    if kind == "modbus":
        lamps = f"""
        [[rig.lamps]]
        lamp = "key"
        bus = "{bus}"
        unit = 1
        doors = {{ steps_per_deg = 100.0, offset = 0, min = -9000, max = 9000 }}
        cone = {{ steps_per_deg = 100.0, offset = 0, min = 0, max = 6000 }}

        [[rig.lamps]]
        lamp = "back"
        bus = "{bus}"
        unit = 2
        cone = {{ steps_per_deg = 50.0, offset = 500, min = 0, max = 6000 }}
        """
    else:
        lamps = f"""
        [[rig.lamps]]
        lamp = "key"
        bus = "{bus}"
        dmx = 1
        bits = 16
        zoom_deg = [10.0, 50.0]

        [[rig.lamps]]
        lamp = "back"
        bus = "{bus}"
        dmx = 5
        bits = 8
        """
    return textwrap.dedent(head) + textwrap.dedent(lamps)


@pytest.fixture(autouse=True)
def _fresh_sim(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A power-cycled simulated rig, and bus locks and journals of this test only (the
    environment is inherited by `rig` subprocesses, so they share them)."""
    monkeypatch.setenv("LAMPRIG_LOCK_DIR", str(tmp_path / "locks"))
    monkeypatch.setenv("LAMPRIG_STATE_DIR", str(tmp_path / "state"))
    reset_sim()
    yield
    reset_sim()


@pytest.fixture
def write_config(tmp_path: Path):
    def make(bus: str, kind: str = "modbus", extra: str = "", lamps: str = LAMPS):
        p = tmp_path / f"rig-{kind}.toml"
        p.write_text(lamps + node_patch(bus, kind, extra), encoding="utf-8")
        return load_config(p)
    return make


@pytest.fixture
def nodes() -> dict[int, LampNode]:
    return {1: LampNode(1, time_scale=SPEED), 2: LampNode(2, time_scale=SPEED)}


@pytest.fixture
def rtu(nodes):
    with PtyRtuServer(nodes, baud=115200) as srv:
        yield srv


@pytest.fixture
def tcp(nodes):
    with TcpNodeServer(nodes) as srv:
        yield srv


@pytest.fixture
def widget():
    with PtyDmxWidget() as w:
        yield w
