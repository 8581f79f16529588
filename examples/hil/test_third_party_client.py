"""A worked example: testing *your* controller against the simulated lamp rig.

`MyConsole` stands for the code under test — a console, PLC program or show-control script
that knows nothing of lamprig and talks plain Modbus TCP (here with pymodbus) to the lamp
nodes, as it would to the real ones (register map: docs/registers.md). The tests use only the
fixtures that the installed lamprig package provides to pytest (`lamp_rig_sim`,
`lampnode_firmware`); they import nothing from lamprig. Each runs twice: against the Python
node simulators and against the lamp-node firmware (its simulator, built on first use).

Run it with `pytest examples/hil` once lamprig is installed (`pip install -e .`).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException

STUDIO = Path(__file__).resolve().parents[2] / "configs" / "studio.toml"

# docs/registers.md: holding registers level_sp 0, door_x_min_sp..cone_sp 1..5, commit 9;
# input registers status 5, level_out 7.
LEVEL_SP, CONE_SP, COMMIT = 0, 5, 9
STATUS_MOVING, STATUS_FADING = 1 << 0, 1 << 1


class MyConsole:
    """A third-party console: sends a cue (level and cone) to a lamp node and commits it,
    retrying a request whose reply does not come."""

    def __init__(self, host: str, port: int, timeout: float = 0.5, retries: int = 4) -> None:
        self.client = ModbusTcpClient(host, port=port, timeout=timeout, retries=0)
        self.retries = retries
        self.seq = 0
        assert self.client.connect(), f"cannot reach {host}:{port}"

    def _with_retries(self, call, *args, **kw):
        for _ in range(self.retries):
            try:
                reply = call(*args, **kw)
            except ModbusException:  # no reply in time: say it again (writes are idempotent)
                continue
            if not reply.isError():
                return reply
            raise RuntimeError(f"the node refused: {reply}")
        raise TimeoutError(f"no reply after {self.retries} tries")

    def send_cue(self, unit: int, level: int, cone: int) -> None:
        self._with_retries(self.client.write_registers, LEVEL_SP, [level], device_id=unit)
        self._with_retries(self.client.write_register, CONE_SP, cone, device_id=unit)
        self.seq += 1
        self._with_retries(self.client.write_register, COMMIT, self.seq, device_id=unit)

    def wait_settled(self, unit: int, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            st = self._with_retries(self.client.read_input_registers, 5, count=1,
                                    device_id=unit).registers[0]
            if not st & (STATUS_MOVING | STATUS_FADING):
                return
            time.sleep(0.05)
        raise TimeoutError("the lamp did not settle")

    def close(self) -> None:
        self.client.close()


@pytest.fixture(params=["python nodes", "firmware nodes"])
def rig_sim(request):
    """Either simulator: the same handle, so one test covers both."""
    name = "lamp_rig_sim" if request.param == "python nodes" else "lampnode_firmware"
    return request.getfixturevalue(name)


def test_my_console_recovers_from_lost_replies(rig_sim):
    rig = rig_sim(STUDIO, listen="modbus-tcp")  # a free loopback port
    rig.faults(unit=1, drop_replies=2)  # the next two replies of unit 1 are lost
    console = MyConsole(host=rig.host, port=rig.port)
    try:
        console.send_cue(unit=1, level=32768, cone=4000)
        console.wait_settled(unit=1)
    finally:
        console.close()
    state = rig.state(unit=1)
    assert state["level"] == 32768 and state["cone_pos"] == 4000
    sent = rig.log.requests(unit=1, function=16)  # what my console sent: FC16, three times
    assert len(sent) == 3 and sent[0]["bytes"].endswith("0000000102" + "8000")
    assert [r["sent"] for r in rig.log.replies(unit=1, function=16)] == [False, False, True]


def test_my_console_reports_a_busy_node(rig_sim):
    rig = rig_sim(STUDIO, listen="modbus-tcp")
    rig.faults(unit=2, exception=6, exception_count=10)  # "server device busy"
    console = MyConsole(host=rig.host, port=rig.port)
    try:
        with pytest.raises(RuntimeError, match="refused"):
            console.send_cue(unit=2, level=1000, cone=1000)
    finally:
        console.close()
    assert rig.state(unit=2)["level"] != 1000  # nothing was acted on
    assert [r["injected"] for r in rig.log.requests(unit=2)] == [["exception"]]
