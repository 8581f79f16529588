"""The Python lamp-node simulator and the firmware (firmware/build/lampnode-sim) answer the
same request frames with the same bytes: register semantics, exceptions, framing, silence.

Reads of dynamic or per-device input registers (serial number, positions while homing) are
left out; every holding register and every exception path is compared byte for byte."""

from __future__ import annotations

import subprocess
import time

import pytest
import serial

from rig.sim.node import LampNode
from rig.sim.rtu import PtyRtuServer, with_crc
from tests.rig_devices.test_hil_firmware import SIM

pytestmark = pytest.mark.skipif(not SIM.exists(),
                                reason="firmware/build/lampnode-sim not built (cmake firmware)")

FRAMES = [
    ("read all holding", "01030000001a", True),
    ("read 126 (too many)", "01030000007e", True),
    ("read past the end", "010300190002", True),
    ("read count 0", "010400000000", True),
    ("commit 0 refused", "010600090000", True),
    ("motor_speed 0 refused", "010600070000", True),
    ("reserved non-zero refused", "0106000f0001", True),
    ("reserved zero accepted", "0106000f0000", True),
    ("write-multiple", "0110000000020400010002", True),
    ("write-multiple all or nothing", "011000070002040000ffff", True),
    ("control reads back 0", "0106000c0002", True),
    ("control out of range", "0106000c0010", True),
    ("unknown function", "0105000000ff00", True),
    ("unit id out of range", "0106000d00f8", True),
    ("baud code out of range", "0106000e0006", True),
    ("travel limits", "0110001000020417700000", True),
    ("byte count mismatch", "0110000000020300ff", True),
    ("read back after all that", "01030000001a", True),
    ("broadcast write: no reply", "000600000100", True),
    ("broadcast took effect", "010300000001", True),
    ("foreign unit: no reply", "020300000001", True),
    ("bad CRC: no reply", "01030000001a0000", False),
]


def exchange(port: serial.Serial, frame: bytes) -> str:
    port.reset_input_buffer()
    port.write(frame)
    deadline = time.monotonic() + 0.3  # generous on a loaded machine; silence costs this
    while not port.in_waiting and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.02)  # the rest of the reply
    return port.read(port.in_waiting).hex()


def test_python_simulator_answers_like_the_firmware():
    fw = subprocess.Popen([str(SIM), "--unit", "1"], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    srv = PtyRtuServer({1: LampNode(1)}, pace=False).start()
    try:
        path = fw.stdout.readline().split()[1]
        a = serial.Serial(path, 115200, timeout=0.1)
        b = serial.Serial(srv.path, 115200, timeout=0.1)
        diffs = []
        for what, hexframe, add_crc in FRAMES:
            raw = bytes.fromhex(hexframe)
            frame = with_crc(raw) if add_crc else raw
            x, y = exchange(a, frame), exchange(b, frame)
            if x != y:
                diffs.append(f"{what}: firmware {x or 'silent'}, python {y or 'silent'}")
        assert not diffs, "\n".join(diffs)
        a.close()
        b.close()
    finally:
        srv.stop()
        fw.terminate()
        fw.wait(5)
