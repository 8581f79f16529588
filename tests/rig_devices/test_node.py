"""The simulated lamp node's dynamics and register semantics against hand-derived values."""

from __future__ import annotations

import pytest

from rig.regmap import encode
from rig.sim.node import LampNode, ModbusException


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def stage(node: LampNode, level: int, doors: tuple[int, int, int, int], cone: int,
          fade_ms: int = 0, speed: int = 4000, accel: int = 20000) -> None:
    words = [level, *(encode(d, "s16") for d in doors), cone, fade_ms, speed, accel]
    node.write_holding(0, words)


def test_staged_setpoints_act_only_on_commit():
    clk = Clock()
    n = LampNode(1, clock=clk)
    stage(n, 30000, (-2000, 2000, -1500, 1500), 4500)
    clk.t = 5.0
    s = n.state()
    assert s["level_out"] == 0 and s["door_x_min_pos"] == -9000 and s["commit_seq"] == 0
    n.write_holding(9, [7])
    assert n.state()["commit_seq"] == 7 and n.state()["level_target"] == 30000


def test_trapezoidal_move_time_by_hand():
    # 7000 steps at v = 4000 steps/s, a = 20000 steps/s²: ramps of v/a = 0.2 s covering
    # v²/(2a) = 400 steps each, cruise (7000 - 800)/4000 = 1.55 s: total 1.95 s
    clk = Clock()
    n = LampNode(1, clock=clk)
    stage(n, 0, (-2000, 9000, -9000, 9000), 3000)
    n.write_holding(9, [1])
    clk.t = 0.1  # in the ramp: x = a t²/2 = 100 steps
    assert n.state()["door_x_min_pos"] == pytest.approx(-8900, abs=3)
    clk.t = 1.0  # 400 + 4000 * 0.8 = 3600 steps
    assert n.state()["door_x_min_pos"] == pytest.approx(-5400, abs=3)
    clk.t = 1.93
    s = n.state()
    assert s["status"] & 1 and s["door_x_min_pos"] != -2000
    clk.t = 1.96
    s = n.state()
    assert s["door_x_min_pos"] == -2000 and not s["status"] & 1


def test_linear_fade():
    clk = Clock()
    n = LampNode(1, clock=clk)
    stage(n, 40000, (-9000, 9000, -9000, 9000), 3000, fade_ms=1000)
    n.write_holding(9, [1])
    clk.t = 0.25
    assert n.state()["level_out"] == 10000 and n.state()["status"] & 2
    clk.t = 1.01
    assert n.state()["level_out"] == 40000 and not n.state()["status"] & 2


def test_exceptions_and_all_or_nothing_writes():
    n = LampNode(1, clock=Clock())
    with pytest.raises(ModbusException) as e:
        n.write_holding(9, [0])
    assert e.value.code == 3
    with pytest.raises(ModbusException) as e:
        n.read_holding(25, 2)
    assert e.value.code == 2
    with pytest.raises(ModbusException) as e:  # motor_speed 0 is below its min 1
        n.write_holding(0, [123, 0, 0, 0, 0, 0, 0, 0])
    assert e.value.code == 3 and n.read_holding(0, 1) == [0]  # nothing written
    with pytest.raises(ModbusException):
        n.read_input(0, 126)


def test_commit_clamps_to_travel_and_latches_fault():
    clk = Clock()
    n = LampNode(1, clock=clk)
    n.write_holding(24, [encode(0, "s16"), encode(5000, "s16")])  # cone travel 0..5000
    stage(n, 0, (-9000, 9000, -9000, 9000), 5800)
    n.write_holding(9, [1])
    s = n.state()
    assert s["cone_target"] == 5000 and s["faults"] == 1 << 6 and s["status"] & 16
    n.write_holding(12, [2])  # clear faults
    assert n.state()["faults"] == 0 and n.read_holding(12, 1) == [0]


def test_stalled_motor_latches_its_fault_and_gives_up():
    clk = Clock()
    n = LampNode(1, clock=clk)
    n.faults.stall = {"door_y_max"}
    stage(n, 0, (-9000, 9000, -9000, 1000), 3000)
    n.write_holding(9, [1])
    clk.t = 0.01
    n.state()
    clk.t = 0.1
    s = n.state()
    assert s["faults"] == 1 << 3 and s["door_y_max_pos"] == 9000
    assert s["door_y_max_target"] == 1000  # the target stays, as in the firmware
    assert not s["status"] & 1  # stopped: a stalled motor does not count as moving


def test_watchdog_takes_safe_level():
    clk = Clock()
    n = LampNode(1, clock=clk)
    n.write_holding(10, [100, 1234])  # watchdog 100 ms, safe level 1234
    stage(n, 50000, (-9000, 9000, -9000, 9000), 3000)
    n.write_holding(9, [1])
    n.frame_received()
    clk.t = 0.05
    assert n.state()["level_out"] == 50000
    clk.t = 0.2
    s = n.state()
    assert s["level_out"] == 1234 and s["status"] & 8
