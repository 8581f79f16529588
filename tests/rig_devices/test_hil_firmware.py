"""Hardware-in-the-loop: the controller against two firmware nodes, one per pseudo-terminal,
same register map; each test runs against the host simulator (firmware/build/lampnode-sim)
and against the firmware built for the STM32F405 running in QEMU (scripts/mcu-sim)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.firmware.lampnode_hil import KIND_PARAMS, REPO, missing, node_command
from tests.rig_devices.helpers import CUE_NODES, EXPECT_NODES, apply_cue


@pytest.fixture(params=KIND_PARAMS)
def node_kind(request) -> str:
    """host: lampnode-sim; mcu: the STM32F405 build in QEMU."""
    why = missing(request.param)
    if why:
        pytest.skip(why)
    return request.param


@pytest.fixture
def firmware_nodes(request, node_kind):
    procs, paths = [], []
    extra = getattr(request, "param", {})
    try:
        for unit in (1, 2):
            p = subprocess.Popen([*node_command(node_kind), "--unit", str(unit), "--baud",
                                  "115200", *extra.get(unit, ())],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 stderr=subprocess.DEVNULL, text=True)
            procs.append(p)
            line = p.stdout.readline().split()
            assert line[0] == "PTY", line
            paths.append(line[1])
        yield paths
    finally:
        for p in procs:
            p.terminate()
            p.wait(5)


# The emulated MCU answers within a few ms, but on a loaded host QEMU can wait longer than the
# controller's default 0.2 s reply timeout for a CPU, and its virtual time (its moves) runs
# slower than the wall clock (0.02-0.33 of it measured under load): a slower device,
# configured as one (reply timeout, and the apply's timeout_s for moves). The stall test's
# apply took 14.7 s of the 20 s once allowed at load 8, so 60 s: still far from what an apply
# that waited the timeout out would take.
BUS_OPTIONS = {"host": "baud=115200", "mcu": "baud=115200&timeout=3.0"}
APPLY_TIMEOUT_S = {"host": 5.0, "mcu": 60.0}


def two_line_config(write_config, paths, kind="host"):
    opts = BUS_OPTIONS[kind]
    cfg = write_config(f"modbus-rtu:{paths[0]}?{opts}")
    text = Path(cfg.path).read_text()
    assert "timeout_s = 5.0" in text
    text = text.replace("timeout_s = 5.0", f"timeout_s = {APPLY_TIMEOUT_S[kind]}").replace(
        'unit = 2', 'unit = 2\n').replace(
        f'lamp = "back"\nbus = "modbus-rtu:{paths[0]}?{opts}"',
        f'lamp = "back"\nbus = "modbus-rtu:{paths[1]}?{opts}"')
    Path(cfg.path).write_text(text)
    return cfg.path


def test_cue_applies_to_firmware_nodes(write_config, firmware_nodes, node_kind):
    from rig.config import load_config
    cfg = load_config(two_line_config(write_config, firmware_nodes, node_kind))
    assert cfg.patch.lamps["back"].bus.startswith(f"modbus-rtu:{firmware_nodes[1]}")
    res = apply_cue(cfg, CUE_NODES)
    assert res.success, res.message
    key, back = res.lamps["key"].reported, res.lamps["back"].reported
    exp1, exp2 = EXPECT_NODES[1], EXPECT_NODES[2]
    assert key["level"] == exp1["level_out"] and key["door_x_min"] == exp1["door_x_min_pos"]
    assert key["door_y_max"] == exp1["door_y_max_pos"] and key["cone"] == exp1["cone_pos"]
    assert back["level"] == exp2["level_out"] and back["cone"] == exp2["cone_pos"]


def test_rig_run_on_firmware_nodes(write_config, firmware_nodes, node_kind):
    path = two_line_config(write_config, firmware_nodes, node_kind)
    run = subprocess.run([sys.executable, "-m", "rig.cli", "run", path, "--backend", "config",
                          "--json"], capture_output=True, text=True, timeout=180,
                         cwd=REPO)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["success"]
    for name, lamp in out["lamps"].items():
        assert lamp["reported"] == lamp["commanded"], name


@pytest.mark.parametrize("firmware_nodes", [{1: ("--stall", "door_x_min")}], indirect=True)
def test_firmware_stall_is_reported_without_waiting_out_the_timeout(write_config,
                                                                     firmware_nodes, node_kind):
    from rig.config import load_config
    cfg = load_config(two_line_config(write_config, firmware_nodes, node_kind))
    res = apply_cue(cfg, CUE_NODES)
    assert not res.success
    assert "failed to move door_x_min: motor stalled" in res.lamps["key"].error
    assert res.lamps["back"].error is None
    assert res.elapsed_s < cfg.patch.timeout_s
    assert res.lamps["key"].reported["door_x_max"] == EXPECT_NODES[1]["door_x_max_pos"]
