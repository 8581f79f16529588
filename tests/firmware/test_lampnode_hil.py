"""Hardware-in-the-loop tests: the firmware simulator driven by an independent Modbus client.

Numbers are derived from rig/registers.json and the motion/fade rules documented in
firmware/README.md; every simulator runs the real firmware core in real time.
"""

from __future__ import annotations

import signal
import time

import pytest
import serial
from pymodbus.exceptions import ModbusIOException

from tests.firmware.lampnode_hil import FAULT, HR, IR, MOTORS, REGISTERS, STATUS, s16, u16


def test_identity_registers(start_sim):
    sim = start_sim("--serial", str(0x12345678), unit=5)
    dev, fw, regmap, ser_hi, ser_lo = sim.ir("device_id", 5)
    assert dev == REGISTERS["device_id"] == 0x4C4E
    assert fw == 0x0100
    assert regmap == REGISTERS["regmap_version"]
    assert (ser_hi, ser_lo) == (0x1234, 0x5678)


def test_holding_registers_read_back_documented_defaults(start_sim):
    sim = start_sim()
    values = sim.hr("level_sp", len(REGISTERS["holding"]))  # one block: 0..25
    expected = [u16(r["default"]) for r in REGISTERS["holding"]]
    assert values == expected


def test_setpoints_commit_then_measured_positions(start_sim):
    sim = start_sim()
    sim.fast_motion()
    sim.wait_still(5.0)  # start-up homing and the move to the default setpoints
    targets = [-4000, 3500, -123, 8000, 4500]
    sim.write("level_sp", 30000, *targets)  # staged: nothing moves yet
    time.sleep(0.1)
    assert sim.ir("commit_seq")[0] == 0
    assert [s16(v) for v in sim.ir("door_x_min_target", 5)] != targets
    sim.write("commit", 41)
    assert sim.ir("commit_seq")[0] == 41
    assert [s16(v) for v in sim.ir("door_x_min_target", 5)] == targets
    sim.wait_still(3.0)
    assert sim.positions() == targets
    assert sim.ir("level_out")[0] == 30000  # fade_ms 0: immediate
    assert sim.hr("commit")[0] == 41
    assert sim.ir("faults")[0] == 0
    assert sim.status() & STATUS["homed"]


def test_move_time_matches_trapezoid(start_sim):
    sim = start_sim()
    sim.fast_motion()
    sim.wait_until(lambda: sim.positions() == [-9000, 9000, -9000, 9000, 3000], 5.0,
                   "the start-up moves to the default setpoints")
    sim.wait_still(1.0)
    # cone 3000 -> 0 at 4000 steps/s, 20000 steps/s^2: 0.2 s ramp (400 steps) each end,
    # 2200 steps of cruise in 0.55 s: 0.95 s in all.
    sim.write("motor_speed", 4000, 20000)
    sim.write("cone_sp", 0)
    t0 = time.monotonic()
    sim.write("commit", 1)
    t1 = time.monotonic()  # the commit was acted on between t0 and t1
    # Each poll's (start, end, cone position): the arrival lies between the start of the
    # last poll that saw the cone still away from 0 and the end of the first that saw it at 0.
    polls = [(t0, t1, None)]
    sim.wait_until(lambda: polls.append((time.monotonic(), s16(sim.ir("cone_pos")[0]),
                                         time.monotonic())) or polls[-1][1] == 0,
                   3.0, "cone at 0")
    if sim.mcu:
        # The emulated MCU's clock is QEMU's virtual time, which a loaded host slows, so the
        # wall clock says little; the node times its own move between the edges of status bit
        # `moving`, in control ticks, and that is exact: the trapezoid to a tick. (Read once
        # the bit has fallen: the position can be read at 0 a pass before the edge is seen.)
        sim.wait_still(1.0)
        assert int(sim.status_fields()["move_ticks"]) in (950, 951)
        return
    # The simulator's clock is the wall clock (it catches up on ticks it was not scheduled
    # for), so the move's 0.95 s lies between what the polls bound, however late each came:
    # at least (start of the last poll that saw it moving) - t1, at most (end of the first
    # that saw it at 0) - t0, give or take 10 ms as before (tick-exact timing is checked in
    # firmware/tests/test_motion.c). On an idle host the polls bound it to a few ms.
    away = [start for start, pos, _ in polls[1:] if pos != 0]
    lo = (max(away) if away else t1) - t1
    hi = polls[-1][2] - t0
    assert lo - 0.01 < 0.95 < hi + 0.01, (lo, hi)


def test_setpoint_clamped_to_limits(start_sim):
    sim = start_sim()
    sim.fast_motion()
    sim.write("cone_hi", 5000)
    sim.write("cone_sp", 7000)
    sim.write("commit", 2)
    assert s16(sim.ir("cone_target")[0]) == 5000
    assert sim.ir("faults")[0] & FAULT["setpoint_clamped"]
    assert sim.status() & STATUS["fault"]
    sim.wait_still(5.0)
    assert s16(sim.ir("cone_pos")[0]) == 5000
    sim.write("control", 0b10)  # clear faults
    assert sim.ir("faults")[0] == 0


def test_level_fade_is_linear(start_sim):
    sim = start_sim()
    sim.write("fade_ms", 600)
    sim.write("level_sp", 60000)
    if sim.mcu:
        # Virtual time (see test_move_time_matches_trapezoid): the console's status line is
        # one snapshot of the node, its level and its tick count together, so the fade is
        # checked exactly in node time: 100 per tick between two samples, 600 ticks in all.
        sim.write("commit", 3)
        a = sim.status_fields()
        sim.sleep(0.1)
        b = sim.status_fields()
        la, lb = int(a["level"]), int(b["level"])
        assert 0 <= la < lb < 60000, (la, lb)
        assert lb - la == 100 * (int(b["ticks"]) - int(a["ticks"]))
        sim.wait_until(lambda: not sim.status() & STATUS["fading"], 1.0, "fade to finish")
        assert sim.ir("level_out")[0] == 60000
        assert int(sim.status_fields()["fade_ticks"]) in (600, 601)
        assert sim.ir("level_target")[0] == 60000
        return
    t0 = time.monotonic()
    sim.write("commit", 3)
    t1 = time.monotonic()  # the commit was acted on between t0 and t1
    time.sleep(0.3)
    ta = time.monotonic()
    level = sim.ir("level_out")[0]
    tb = time.monotonic()  # and the level sampled between ta and tb
    assert sim.status() & STATUS["fading"] or level == 60000
    # 100 per ms, so the level lies between 100 * (ta - t1) and 100 * (tb - t0) in ms,
    # give or take a tick (100).
    lo, hi = 100 * 1000 * (ta - t1) - 200, min(60000, 100 * 1000 * (tb - t0) + 200)
    assert lo <= level <= hi, (lo, level, hi)
    assert sim.ir("level_target")[0] == 60000
    sim.wait_until(lambda: sim.ir("level_out")[0] == 60000, 1.0, "fade to finish")
    assert not sim.status() & STATUS["fading"]


def test_exception_responses(start_sim):
    sim = start_sim()
    c, unit = sim.client, sim.unit
    n_hr, n_ir = len(REGISTERS["holding"]), len(REGISTERS["input"])
    cases = [
        (c.read_holding_registers(n_hr, count=1, device_id=unit), 2),
        (c.read_holding_registers(n_hr - 1, count=2, device_id=unit), 2),
        (c.read_input_registers(n_ir, count=1, device_id=unit), 2),
        (c.write_register(n_hr, 0, device_id=unit), 2),
        (c.write_register(HR["commit"], 0, device_id=unit), 3),
        (c.write_register(HR["reserved_15"], 1, device_id=unit), 3),
        (c.write_register(HR["unit_id"], 248, device_id=unit), 3),
        (c.write_register(HR["control"], 16, device_id=unit), 3),
        (c.write_registers(HR["fade_ms"], [10, 0], device_id=unit), 3),  # motor_speed 0
        (c.read_coils(0, count=1, device_id=unit), 1),
    ]
    for resp, code in cases:
        assert resp.isError(), resp
        assert resp.exception_code == code, resp
    # A refused multi-write changed nothing.
    assert sim.hr("fade_ms", 2) == [0, 4000]
    assert sim.hr("reserved_15") == [0]


def test_device_failure_when_eeprom_save_fails(start_sim, tmp_path):
    (tmp_path / "dir").mkdir()
    sim = start_sim("--eeprom", str(tmp_path / "dir" / "eeprom.bin"))
    (tmp_path / "dir").rmdir()  # nowhere to save now
    resp = sim.client.write_register(HR["control"], 0b100, device_id=sim.unit)  # save
    assert resp.isError() and resp.exception_code == 4


def test_diagnostics_echo(start_sim):
    sim = start_sim()
    resp = sim.client.diag_query_data(b"\xa5\x5a", device_id=sim.unit)
    assert not resp.isError(), resp
    assert resp.message == b"\xa5\x5a"


def test_foreign_unit_is_silent_and_broadcast_acted_on(start_sim):
    sim = start_sim(unit=7)
    sim.assert_silent("read_input_registers", 0, count=1, device_id=8)
    assert sim.ir("device_id") == [REGISTERS["device_id"]]  # the line recovers at once
    sim.client.write_register(HR["fade_ms"], 1234, device_id=0, no_response_expected=True)
    time.sleep(0.05)
    assert sim.hr("fade_ms") == [1234]


def test_noise_on_the_line_is_ignored(start_sim):
    sim = start_sim()
    with serial.Serial(sim.path, 115200, timeout=0.1) as raw:
        raw.write(b"\xff\x00\x13\x37 line noise \x01\x03\x00")
        raw.flush()
        assert raw.read(64) == b""  # nothing answers noise
    time.sleep(0.01)
    assert sim.ir("device_id") == [REGISTERS["device_id"]]


def test_client_can_close_and_reopen_the_port(start_sim):
    sim = start_sim()
    sim.write("fade_ms", 77)
    for _ in range(3):
        sim.client.close()
        assert sim.client.connect()
        assert sim.hr("fade_ms") == [77]
    # A client that gave up on a reply (left it unread) does not get it as the next answer.
    # The whole reply (7 bytes) is waited for, unread: had the next request gone out first,
    # a late reply would be the answer to it (an emulated MCU lags by far more than 50 ms).
    with serial.Serial(sim.path, 115200, timeout=0.05) as raw:
        raw.write(bytes.fromhex("010400040001") + b"\x70\x0b")  # unit 1: input 4 (serial_lo)
        deadline = time.monotonic() + 30.0
        while raw.in_waiting < 7:
            assert time.monotonic() < deadline, f"no whole reply in 30 s: {raw.in_waiting} bytes"
            time.sleep(0.01)
    assert sim.ir("device_id") == [REGISTERS["device_id"]]


def test_drop_every_nth_request(start_sim):
    sim = start_sim("--drop-every", "3")
    answered = []
    for _ in range(9):
        try:
            sim.client.read_input_registers(0, count=1, device_id=sim.unit)
            answered.append(True)
        except ModbusIOException:
            answered.append(False)
    assert answered == [True, True, False] * 3
    # Switch it off at run time.
    assert sim.control("drop 0") == "OK drop 0"
    for _ in range(6):
        sim.ir("device_id")


def test_stall_fault_from_the_command_line(start_sim):
    sim = start_sim("--stall", "cone")
    # The cone is parked at 0 and told to go to its default 3000 at start-up: it never moves.
    sim.wait_until(lambda: sim.ir("faults")[0] & FAULT["stall_cone"], 2.0, "stall fault")
    assert sim.status() & STATUS["fault"]
    assert s16(sim.ir("cone_pos")[0]) == 0
    # The doors are unaffected.
    sim.fast_motion()
    sim.wait_still(5.0)
    assert sim.positions()[:4] == [-9000, 9000, -9000, 9000]


def test_stall_injected_at_run_time_then_recovered(start_sim):
    sim = start_sim()
    sim.fast_motion()
    sim.wait_still(5.0)
    assert sim.control("stall door_y_min") == "OK stall door_y_min"
    sim.write("door_y_min_sp", 2000)
    sim.write("commit", 5)
    sim.wait_until(lambda: sim.ir("faults")[0] & FAULT["stall_door_y_min"], 2.0, "stall")
    assert sim.positions()[MOTORS.index("door_y_min")] == -9000
    assert not sim.status() & STATUS["moving"]  # a stalled motor is stopped
    assert sim.control("unstall") == "OK unstall all"
    sim.write("control", 0b10)  # clear faults: the motor resumes towards its target
    sim.wait_still(3.0)
    assert sim.positions()[MOTORS.index("door_y_min")] == 2000
    assert sim.ir("faults")[0] == 0


def test_watchdog_expiry_when_the_controller_goes_quiet(start_sim):
    sim = start_sim()
    sim.fast_motion()
    sim.wait_still(5.0)
    sim.write("safe_level", 1000)
    sim.write("level_sp", 50000)
    sim.write("commit", 6)
    sim.write("cone_sp", 0)  # a long slow move, to be cut short by the watchdog
    sim.write("motor_speed", 2000, 20000)
    sim.write("watchdog_ms", 500)
    sim.write("commit", 7)
    assert sim.ir("level_out")[0] == 50000
    sim.sleep(0.8)  # silence (on the MCU: 0.8 s of node time, not of wall time)
    st = sim.status()
    assert st & STATUS["watchdog_tripped"]
    assert sim.ir("level_out")[0] == 1000  # fade_ms 0: at once
    sim.wait_still(1.0)
    cone = s16(sim.ir("cone_pos")[0])
    assert 0 < cone < 3000  # stopped partway (3000 -> 0 takes 1.6 s at 2000 steps/s)
    assert s16(sim.ir("cone_target")[0]) == cone
    # Talking again does not undo the trip; the next commit does. (The watchdog is switched
    # off first so that a scheduling hiccup on a loaded machine cannot trip it again.)
    assert sim.status() & STATUS["watchdog_tripped"]
    sim.write("watchdog_ms", 0)
    assert sim.status() & STATUS["watchdog_tripped"]
    sim.write("commit", 8)
    assert not sim.status() & STATUS["watchdog_tripped"]
    assert sim.ir("level_out")[0] == 50000


def test_several_simulators_at_once(start_sim):
    sims = [start_sim("--serial", str(100 + u), unit=u) for u in (1, 2, 3)]
    assert len({s.path for s in sims}) == 3
    for s in sims:
        assert s.ir("serial_lo") == [100 + s.unit]
        s.assert_silent("read_input_registers", 0, count=1, device_id=s.unit % 3 + 1)
    for s in sims:
        s.write("level_sp", 1000 * s.unit)
        s.write("commit", s.unit)
    for s in sims:
        assert s.ir("level_out") == [1000 * s.unit]


def test_several_nodes_sharing_one_line(start_sim):
    bus = start_sim("--unit", "2", "--unit", "3", "--serial", "500", unit=1)  # units 1, 2, 3
    for unit in (1, 2, 3):
        r = bus.client.read_input_registers(IR["serial_lo"], count=1, device_id=unit)
        assert r.registers == [500 + unit - 1]
    bus.assert_silent("read_input_registers", 0, count=1, device_id=4)
    # Back-to-back traffic to different nodes, and a fault injected into one of them.
    assert bus.control("@3 stall cone") == "OK stall cone"
    for unit in (1, 2, 3):
        bus.client.write_registers(HR["motor_speed"], [30000, 60000], device_id=unit)
    # Node 3's cone must move to show its stall: its start-up move may be over by now (the
    # host simulator runs it in real time while the test was not scheduled).
    bus.client.write_register(HR["cone_sp"], 1500, device_id=3)
    bus.client.write_register(HR["commit"], 3, device_id=3)

    def faults(unit: int) -> int:
        return bus.client.read_input_registers(IR["faults"], count=1,
                                               device_id=unit).registers[0]

    bus.wait_until(lambda: faults(3) & FAULT["stall_cone"], 2.0, "node 3's cone stall fault")
    assert faults(1) == faults(2) == 0
    assert bus.control("status").count("STATUS") == 3
    # A broadcast commit: every node acts on it, none answers.
    for unit in (1, 2, 3):
        bus.client.write_register(HR["level_sp"], 10000 * unit, device_id=unit)
    bus.client.write_register(HR["commit"], 77, device_id=0, no_response_expected=True)
    time.sleep(0.05)
    for unit in (1, 2, 3):
        r = bus.client.read_input_registers(IR["level_out"], count=1, device_id=unit)
        assert r.registers == [10000 * unit]
        r = bus.client.read_input_registers(IR["commit_seq"], count=1, device_id=unit)
        assert r.registers == [77]


def test_eeprom_persists_settings_and_corruption_falls_back(start_sim, tmp_path):
    image = tmp_path / "node.eeprom"
    sim = start_sim("--eeprom", str(image))
    sim.write("watchdog_ms", 2500)
    sim.write("cone_lo", -100, 4000)
    sim.write("control", 0b100)  # save
    assert sim.stop() == 0
    assert image.stat().st_size > 0

    again = start_sim("--eeprom", str(image))
    assert again.hr("watchdog_ms") == [2500]
    assert [s16(v) for v in again.hr("cone_lo", 2)] == [-100, 4000]
    assert again.ir("faults") == [0]
    assert again.stop() == 0

    data = bytearray(image.read_bytes())
    data[8] ^= 0x01
    image.write_bytes(bytes(data))
    corrupt = start_sim("--eeprom", str(image))
    assert corrupt.ir("faults")[0] & FAULT["eeprom_corrupt"]
    assert corrupt.hr("watchdog_ms") == [0]  # defaults
    assert [s16(v) for v in corrupt.hr("cone_lo", 2)] == [0, 6000]


def test_unit_id_from_eeprom_after_save_and_restart(start_sim, tmp_path):
    image = tmp_path / "node.eeprom"
    sim = start_sim("--eeprom", str(image), unit=1)
    sim.write("unit_id", 9)
    sim.write("control", 0b100)  # save
    assert sim.ir("device_id") == [REGISTERS["device_id"]]  # still unit 1 until restart
    assert sim.stop() == 0
    # Without --unit the persisted id applies.
    nine = start_sim("--eeprom", str(image), unit=9, pass_unit=False)
    assert nine.ir("device_id") == [REGISTERS["device_id"]]
    assert nine.hr("unit_id") == [9]
    nine.assert_silent("read_input_registers", 0, count=1, device_id=1)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_clean_exit_on_signal(start_sim, sig):
    sim = start_sim()
    sim.ir("device_id")
    t0 = time.monotonic()
    assert sim.stop(sig) == 0
    assert time.monotonic() - t0 < 1.0


def test_status_control_command(start_sim):
    sim = start_sim()
    line = sim.control("status")
    assert line.startswith("STATUS unit=1 ")
    assert sim.control("bogus").startswith("ERR")
    assert IR["status"] == 5
