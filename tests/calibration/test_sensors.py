"""Lux sensors: the [[rig.sensors]] tables, their encodings (by hand), reading them through
real protocol stacks (our TCP server and a pseudo-terminal RTU line, read by pymodbus), the
simulated truth behind them, and the sensors' bad days."""

from __future__ import annotations

import math
import struct

import pytest

from rig.config import parse_config
from rig.devices import open_bus
from rig.devices.sim import reset_sim
from rig.errors import ConfigError
from rig.sensors import Sensor, check_value, read_sensor, sensors_of
from rig.sim.rtu import PtyRtuServer
from rig.sim.sensor import SensorNode
from rig.sim.tcp import TcpNodeServer
from tests.calibration.truth import STUDIO
from tests.support.servers import RigSim

LAMPS = {"lamps": [{"name": "key", "position": [0, 0, 3], "aim": [0, 0, -1],
                    "intensity_cd": 1000.0}],
         "targets": [{"name": "face", "position": [0, 0, 1]}]}


def _cfg(sensor: dict, lamp_unit: int = 1):
    rig = {"rig": {"lamps": [{"lamp": "key", "bus": "modbus-tcp:127.0.0.1:5020",
                              "unit": lamp_unit}],
                   "sensors": [sensor]}}
    return parse_config({**LAMPS, **rig}, "rig.toml")


BASE = {"name": "s", "target": "face", "bus": "modbus-tcp:127.0.0.1:5020", "unit": 10,
        "class": "B", "max_lux": 20000.0}


def test_a_sensor_table_is_read():
    (s,) = sensors_of(_cfg(BASE))
    assert (s.unit, s.register, s.format, s.word_order, s.uncertainty) == (10, 0, "float32",
                                                                            "big", 0.05)


@pytest.mark.parametrize("change, expect", [
    ({"target": "nose"}, "key 'target': no target named 'nose'"),
    ({"unit": 1}, "key 'unit': unit 1 on 'modbus-tcp:127.0.0.1:5020' is already 'key'"),
    ({"bus": "dmx:/dev/ttyUSB1"}, "cannot carry Modbus"),
    ({"format": "f32"}, "key 'format': must be one of float32, u32, u16"),
    ({"format": "u16", "word_order": "little"}, "has no word order"),
    ({"scale": 2.0}, "a float32 value is in lux already"),
    ({"uncertainty": 0.1}, "give either 'class'"),
    ({"max_lux": 0}, "key 'max_lux': must be > 0"),
    ({"position": [0, 0, 1]}, "give either 'target' or 'position'"),
    ({"regster": 3}, "unknown key (did you mean 'register'?)"),
])
def test_bad_sensor_tables_are_one_line_errors(change, expect):
    with pytest.raises(ConfigError) as e:
        _cfg({**BASE, **change})
    assert expect in str(e.value) and "rig.toml: [rig] sensor 's'" in str(e.value)


def test_encodings_by_hand():
    # 812.5 lx as IEEE 754 single: 0x444B2000
    f = Sensor("a", "x", 1, 0, "float32", 0.05, 1e4)
    assert f.encode(812.5) == [0x444B, 0x2000] and f.decode([0x444B, 0x2000]) == 812.5
    le = Sensor("a", "x", 1, 0, "float32", 0.05, 1e4, word_order="little")
    assert le.decode([0x2000, 0x444B]) == 812.5
    u32 = Sensor("a", "x", 1, 0, "u32", 0.05, 1e6, scale=0.01)  # 81250 = 0x00013D62
    assert u32.decode([0x0001, 0x3D62]) == pytest.approx(812.5)
    u16 = Sensor("a", "x", 1, 0, "u16", 0.05, 1e4)
    assert u16.decode([812]) == 812.0
    assert check_value(f, math.nan).startswith("reads an impossible value")
    assert check_value(f, -1.0).startswith("reads an impossible value")
    assert check_value(f, 1e4).startswith("is saturated")
    assert check_value(u16, 65535.0).startswith("is saturated")


def _sensor_on(srv_url: str, register: int, fmt: str, order: str = "big",
               scale: float = 1.0) -> Sensor:
    return Sensor("s", srv_url, 10, register, fmt, 0.05, 20000.0, word_order=order,
                  scale=scale)


@pytest.mark.parametrize("register, fmt, order, scale", [
    (0, "float32", "big", 1.0), (2, "float32", "little", 1.0), (4, "u32", "big", 0.01),
    (6, "u16", "big", 1.0)])
def test_the_generic_map_over_modbus_tcp(register, fmt, order, scale):
    node = SensorNode(10, lambda: 812.37, 20000.0)
    with TcpNodeServer({10: node}) as srv:
        bus = open_bus(srv.url, "modbus")
        try:
            r = read_sensor(bus, _sensor_on(srv.url, register, fmt, order, scale))
        finally:
            bus.close()
    want = {"u16": 812.0, "u32": 812.37}.get(fmt, struct.unpack(">f", struct.pack(">f",
                                                                                 812.37))[0])
    assert r.ok and r.lux == pytest.approx(want, abs=1e-9)


def test_a_sensor_shares_an_rtu_line_with_a_lamp_node_and_saturates():
    from rig.sim.node import LampNode

    nodes = {1: LampNode(1), 10: SensorNode(10, lambda: 25000.0, 20000.0)}
    with PtyRtuServer(nodes, baud=115200) as srv:
        bus = open_bus(f"modbus-rtu:{srv.path}?baud=115200", "modbus")
        try:
            r = read_sensor(bus, _sensor_on("x", 0, "float32"))
            status = bus.read_input(10, 7, 3)
            lamp = bus.read_input(1, 0, 1)
        finally:
            bus.close()
    assert not r.ok and r.problem.startswith("is saturated (20000 lx")
    assert status == [1, 0x4C58, 1]  # saturated bit, device id "LX", map version 1
    assert lamp == [19534]  # the lamp node still answers on the same line


def test_a_silent_sensor_is_reported_not_chased():
    node = SensorNode(10, lambda: 100.0, 20000.0)
    node.faults.drop_requests = 1000
    with TcpNodeServer({10: node}) as srv:
        bus = open_bus(srv.url + "?timeout=0.1", "modbus")
        try:
            r = read_sensor(bus, _sensor_on(srv.url, 0, "float32"), retries=1)
        finally:
            bus.close()
    assert not r.ok and r.problem.startswith("did not answer")
    assert node.faults.requests_seen == 2  # one try and one retry, no more


def test_the_simulated_truth_reads_the_device_state(tmp_path):
    """A sensor of the in-process sim reads the truth at the state the devices report."""
    from rig.apply import Options, apply_settings
    from rig.config import load_config
    from rig.measure import simulated_truth
    from rig.sensors import SensorBuses
    from twin.prediction import predict
    from twin.scene import LampSetting

    reset_sim()
    cfg = load_config(STUDIO)
    world = simulated_truth(cfg, str(STUDIO.with_name("studio-truth.toml")), ("sim?speed=50",))
    settings = {n: LampSetting(level=lv) for n, lv in
                {"key": 0.6, "fill": 0.0, "back": 0.0, "cyc": 0.0}.items()}
    assert apply_settings(cfg.patch, cfg.scene, settings,
                          Options(backends=("sim?speed=50",))).success
    truth = load_config(STUDIO.with_name("studio-truth.toml"))
    # by the truth's own model: key at level 0.6 (16-bit: 39321/65535), ambient 60 lx
    lv = round(0.6 * 65535) / 65535
    want = predict(truth.scene.with_settings({**settings, "key": LampSetting(level=lv)})).lux
    sensors = sensors_of(cfg)
    with SensorBuses(sensors, ("sim",)) as buses:
        got = [buses.read(s) for s in sensors]
    for s, r in zip(sensors, got, strict=True):
        i = [t.name for t in truth.scene.targets].index(s.target)
        assert r.ok and abs(r.lux - want[i]) <= 4 * s.uncertainty * want[i] + 1.0
    assert world.level == "direct"
    reset_sim()


def test_rig_sim_serves_sensors_reading_the_truth():
    """`rig sim --truth` serves the sensors beside the lamp nodes over Modbus TCP."""
    from rig.config import load_config
    from twin.prediction import predict
    from twin.scene import LampSetting

    truth_file = STUDIO.with_name("studio-truth.toml")
    with RigSim(STUDIO, "modbus-tcp:127.0.0.1:0", args=("--truth", str(truth_file))) as sim:
        line = sim.announced[0]
        assert line.startswith("TCP modbus-tcp:127.0.0.1:"), line
        url = sim.where["TCP"]
        assert "units [1, 2, 10, 11, 12, 13]" in line
        bus = open_bus(url, "modbus")
        try:
            (s,) = [x for x in sensors_of(load_config(STUDIO)) if x.name == "cyc-wall"]
            r = read_sensor(bus, replace_bus(s, url))
        finally:
            bus.close()
    truth = load_config(truth_file)
    # fresh lamp nodes are at level 0; the DMX lamps (no DMX listener) keep the truth's state
    want = predict(truth.scene.with_settings({"key": LampSetting(level=0.0),
                                              "back": LampSetting(level=0.0)})).lux[3]
    assert r.ok and abs(r.lux - want) <= 4 * s.uncertainty * want + 1.0, (r, want)


def replace_bus(s: Sensor, url: str) -> Sensor:
    from dataclasses import replace

    return replace(s, bus=url)


def test_the_truth_is_read_mid_fade():
    """While a lamp node fades, the simulated world lights the truth at the level the node
    reports at that moment, not at the cue's target."""
    import time

    from rig.apply import Options, apply_settings
    from rig.config import load_config
    from rig.devices.sim import SIM_LINES
    from rig.measure import simulated_truth
    from twin.prediction import predict
    from twin.scene import LampSetting

    cfg = load_config(STUDIO)
    # a 5 s fade (the studio's is 0.5 s): a loaded machine that takes a few tenths of a second
    # between the samples below must still find the fade under way
    object.__setattr__(cfg.patch, "fade_ms", 5000)
    world = simulated_truth(cfg, str(STUDIO.with_name("studio-truth.toml")), ("sim",))
    truth = load_config(STUDIO.with_name("studio-truth.toml"))
    off = {n: LampSetting(level=0.0) for n in ("key", "fill", "back", "cyc")}
    assert apply_settings(cfg.patch, cfg.scene, off, Options(backends=("sim",))).success
    up = {**off, "back": LampSetting(level=1.0)}
    assert apply_settings(cfg.patch, cfg.scene, up, Options(backends=("sim",),
                                                            wait=False)).success
    node = SIM_LINES[cfg.patch.lamps["back"].bus][cfg.patch.lamps["back"].unit]
    end = time.monotonic() + 30.0
    while node.state()["level_out"] / 65535 <= 0.05:  # the fade under way
        assert time.monotonic() < end, "the back lamp's fade did not start in 30 s"
        time.sleep(0.01)
    hair = next(t for t in truth.scene.targets if t.name == "hair")
    before = node.state()["level_out"] / 65535
    got = float(world.true_lux([("hair", hair.position, hair.normal)])[0])
    after = node.state()["level_out"] / 65535
    assert 0.05 < before <= after < 0.95  # mid-fade
    lo, hi = (predict(truth.scene.with_settings({**off, "back": LampSetting(level=lv)})).lux[2]
              for lv in (before, after))
    full = predict(truth.scene.with_settings(up)).lux[2]
    assert lo - 1e-9 <= got <= hi + 1e-9 < full
    reset_sim()


def test_a_simulated_sensors_calibration_error_is_seeded_and_systematic():
    from rig.config import load_config
    from rig.sim.world import World

    cfg = load_config(STUDIO)
    truth = load_config(STUDIO.with_name("studio-truth.toml"))
    a, b, c = World(cfg, truth, 3, bias=0.05), World(cfg, truth, 3, bias=0.05), \
        World(cfg, truth, 4, bias=0.05)
    assert a.factor == b.factor and a.factor != c.factor
    assert World(cfg, truth, 3).factor == {n: 1.0 for n in a.sensors}
    name = max(a.factor, key=lambda k: abs(a.factor[k] - 1))
    s = a.sensors[name]
    pos, nrm = a.place(s)
    true = float(a.true_lux([(name, pos, nrm)])[0])
    n = 200
    mean = sum(a.sensor_lux(name) for _ in range(n)) / n
    # the mean of many reads keeps the factor: averaging does not remove it
    assert abs(mean / (true * a.factor[name]) - 1) <= 4 * s.uncertainty / n ** 0.5
    assert abs(a.factor[name] - 1) > 4 * s.uncertainty / n ** 0.5  # something to see


def test_a_sensors_systematic_error_is_read_and_checked():
    (s,) = sensors_of(_cfg({**BASE, "systematic": 0.02}))
    assert s.systematic == 0.02 and sensors_of(_cfg(BASE))[0].systematic == 0.0
    with pytest.raises(ConfigError) as e:
        _cfg({**BASE, "systematic": -0.1})
    assert "rig.toml: [rig] sensor 's': key 'systematic': must be >= 0" in str(e.value)
