"""Each fault class, set each of the four ways (the `--fault` flag, the control API, stdin,
the fixture's ``faults()``), seen by a plain pymodbus client and in the traffic log, against
the Python nodes and the firmware simulator alike.

Written as a user of the installed plugin would: nothing here comes from ``rig`` (the
fixtures ``lamp_rig_sim`` and ``lampnode_firmware`` are the plugin's). Register addresses
are docs/registers.md's. Each (node kind, way) starts one rig of nine nodes and gives every
fault class a node of its own, so the sixteen runs cost eight start-ups.
"""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import pytest
from pymodbus import FramerType
from pymodbus.client import ModbusSerialClient, ModbusTcpClient
from pymodbus.exceptions import ModbusException

CONFIG = Path(__file__).with_name("nine_nodes.toml")
FADE_MS, CONE_SP, COMMIT = 6, 5, 9  # holding registers
IR_FAULTS, STALL_CONE = 6, 1 << 4  # input register "faults", its stall_cone bit
# [s] client timeouts: for a reply that must come; for one that must not (a late reply
# would still be caught: the log says what was injected)
PATIENT_S, QUICK_S = 10.0, 0.3

FAULTS = {  # unit → the fault fields it gets (one fault class each)
    1: {"drop_replies": 2}, 2: {"drop_requests": 1}, 3: {"drop_rate": 1.0},
    4: {"delay_s": 1.0, "delay_count": 1}, 5: {"corrupt_crc": 1},
    6: {"exception": 6, "exception_count": 2, "exception_fc": 3},
    7: {"disconnect_after": 1}, 8: {"stall": ["cone"]}, 9: {"drop_request_rate": 1.0},
}


def as_text(unit: int, fields: dict) -> str:
    """The `--fault` / stdin spelling of ``fields``: "unit=8 stall=cone"."""
    words = [f"{k}={','.join(v) if isinstance(v, list) else v}" for k, v in fields.items()]
    return " ".join([f"unit={unit}", *words])


def post(url: str, body: dict) -> dict:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.load(r)


class Way:
    """How the test sets faults and reconnects a node: one of the four ways."""

    def __init__(self, name: str, rig) -> None:
        self.name, self.rig = name, rig

    def set_all(self) -> None:
        for unit, fields in FAULTS.items():
            if self.name == "control":
                got = post(f"{self.rig.control_url}/units/{unit}/faults", fields)["faults"]
            elif self.name == "stdin":
                reply = self.rig.command(f"fault {as_text(unit, fields)}")
                assert reply.startswith("OK "), reply
                got = json.loads(reply[3:])["faults"]
            elif self.name == "fixture":
                got = self.rig.faults(unit=unit, **fields)
            else:  # flag: set at start
                got = self.rig.faults(unit=unit)
            for k, v in fields.items():
                assert got[k] == v, (unit, k, got)

    def reconnect(self, unit: int) -> None:
        if self.name == "control":
            post(f"{self.rig.control_url}/units/{unit}/reconnect", {})
        elif self.name == "stdin":
            assert self.rig.command(f"reconnect {unit}").startswith("OK ")
        else:
            self.rig.reconnect(unit=unit)


@pytest.fixture(params=["python", "firmware"])
def start(request):
    """The plugin's factory for this node kind: the same handle either way."""
    return request.getfixturevalue(
        "lamp_rig_sim" if request.param == "python" else "lampnode_firmware")


def tcp(rig, timeout: float) -> ModbusTcpClient:
    client = ModbusTcpClient(rig.host, port=rig.port, timeout=timeout, retries=0)
    assert client.connect()
    return client


def silent(call, *args, **kw) -> bool:
    """True when the request got no reply (pymodbus raises when none came in time)."""
    try:
        call(*args, **kw)
    except ModbusException:
        return True
    return False


def fade(client, unit: int) -> int:
    r = client.read_holding_registers(FADE_MS, count=1, device_id=unit)
    assert not r.isError(), r
    return r.registers[0]


def check_drops(rig, patient, quick) -> None:
    assert silent(quick.write_register, FADE_MS, 101, device_id=1)
    assert silent(quick.write_register, FADE_MS, 102, device_id=1)
    assert fade(patient, 1) == 102  # both acted on, neither answered
    assert [(r["sent"], r["injected"]) for r in rig.log.replies(unit=1, function=6)] == [
        (False, ["drop_replies"])] * 2
    assert silent(quick.write_register, FADE_MS, 201, device_id=2)
    assert fade(patient, 2) == 0  # lost on the way: never acted on
    assert [r["injected"] for r in rig.log.requests(unit=2)] == [["drop_requests"], []]
    for unit, fault in ((3, "drop_rate"), (9, "drop_request_rate")):
        assert silent(quick.read_holding_registers, FADE_MS, count=1, device_id=unit)
        assert [r["injected"] for r in rig.log.injected(unit=unit)] == [[fault]]


def check_delay_and_exception(rig, patient) -> None:
    t0 = time.monotonic()
    fade(patient, 4)
    assert time.monotonic() - t0 >= 1.0  # delay_s: a lower bound, safe on a loaded host
    fade(patient, 4)
    assert [r["injected"] for r in rig.log.replies(unit=4)] == [["delay_s"], []]
    for _ in range(2):
        r = patient.read_holding_registers(FADE_MS, count=1, device_id=6)
        assert r.isError() and r.exception_code == 6, r
        assert not patient.read_input_registers(0, count=1, device_id=6).isError()  # FC04
    assert fade(patient, 6) == 0  # the count is used up
    assert [r["injected"] for r in rig.log.requests(unit=6, function=3)] == [
        ["exception"], ["exception"], []]


def check_corrupt_crc(rig) -> None:
    rtu = ModbusSerialClient(port=rig.pty, framer=FramerType.RTU, baudrate=115200,
                             timeout=QUICK_S, retries=0)
    assert rtu.connect()
    try:
        assert silent(rtu.read_holding_registers, FADE_MS, count=1, device_id=5)
        rtu.close()
        rtu = ModbusSerialClient(port=rig.pty, framer=FramerType.RTU, baudrate=115200,
                                 timeout=PATIENT_S, retries=0)
        assert rtu.connect()
        assert fade(rtu, 5) == 0
    finally:
        rtu.close()
    assert [r["injected"] for r in rig.log.replies(unit=5)] == [["corrupt_crc"], []]


def check_disconnect(rig, way: Way) -> None:
    client = tcp(rig, PATIENT_S)
    assert fade(client, 7) == 0
    assert silent(client.read_holding_registers, FADE_MS, count=1, device_id=7)
    client.close()
    quick = tcp(rig, QUICK_S)
    assert silent(quick.read_holding_registers, FADE_MS, count=1, device_id=7)  # still gone
    quick.close()
    assert rig.faults(unit=7)["disconnected"] is True
    way.reconnect(7)
    client = tcp(rig, PATIENT_S)
    assert fade(client, 7) == 0
    client.close()
    assert [r["injected"] for r in rig.log.requests(unit=7)] == [
        [], ["disconnect_after"], ["disconnected"], []]


def check_stall(rig, patient) -> None:
    assert not patient.write_register(CONE_SP, 5000, device_id=8).isError()
    assert not patient.write_register(COMMIT, 1, device_id=8).isError()
    deadline = time.monotonic() + 30
    while not rig.state(unit=8)["faults"] & STALL_CONE:
        assert time.monotonic() < deadline, rig.state(unit=8)
        time.sleep(0.05)
    r = patient.read_input_registers(IR_FAULTS, count=1, device_id=8)
    assert r.registers[0] & STALL_CONE  # what the controller reads, too
    assert rig.state(unit=8)["cone_pos"] != 5000


@pytest.mark.parametrize("way", ["flag", "control", "stdin", "fixture"])
def test_every_fault_class(start, way):
    flags = [as_text(u, f) for u, f in FAULTS.items()] if way == "flag" else []
    rig = start(CONFIG, listen=["modbus-tcp", "modbus-rtu"], faults=flags)
    w = Way(way, rig)
    w.set_all()
    patient, quick = tcp(rig, PATIENT_S), tcp(rig, QUICK_S)
    try:
        check_drops(rig, patient, quick)
        check_delay_and_exception(rig, patient)
        check_stall(rig, patient)
    finally:
        patient.close()
        quick.close()
    check_corrupt_crc(rig)
    check_disconnect(rig, w)


def test_a_bad_fault_is_one_line_and_changes_nothing(lamp_rig_sim):
    rig = lamp_rig_sim(CONFIG, listen="modbus-tcp")
    before = rig.faults(unit=1)
    with pytest.raises(Exception, match=r"corrupt_crc: only an RTU line has a CRC") as exc:
        rig.faults(unit=1, drop_replies=1, corrupt_crc=1)
    assert "\n" not in str(exc.value)
    assert rig.faults(unit=1) == before
    assert rig.command("fault unit=1 stall=con").startswith(
        "ERROR stall: unknown motor 'con' (did you mean 'cone'?)")
