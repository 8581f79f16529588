"""The Python lamp-node simulator and the firmware (firmware/build/lampnode-sim) answer the
same request frames with the same bytes: register semantics, exceptions, framing, silence.

Each request and each expected reply below was written out by hand from the Modbus
Application Protocol v1.1b3 and Modbus over Serial Line v1.02 (unit, function, data,
CRC-16 low byte first) and from the register map's defaults (rig/registers.json); the CRCs
are checked with pymodbus's CRC, an implementation independent of ours. Each side must give
exactly the expected bytes, so a side that stays silent where a reply is due fails, and the
two sides agree byte for byte. Reads of dynamic input registers (serial number, positions,
status) are left out; targets, commit sequence and faults are deterministic.

Framing (both sides): a request ends when the bytes from some offset form a request of the
length its function code implies with a good CRC (noise and partial frames before it are
dropped), or at a silence (t3.5) if its CRC holds. A run longer than 256 bytes — the
longest RTU ADU (Serial Line §2.5.1.1) — cannot be a frame and is dropped: an FC16 of 124
registers (257 bytes) gets no reply. Its quantity is past the limit of 123 too, and an FC16
asking for 124 registers in a frame that fits gets exception 03 (Application Protocol
§6.12: quantity outside 1..123 → 03). Two requests in one write are not compared: on a
half-duplex line a master waits for the reply before it sends again (the firmware's host
port drops an unread reply when it sends the next one).
"""

from __future__ import annotations

import subprocess
import time

import pytest
import serial
from pymodbus.framer.rtu import FramerRTU

from rig.sim.node import LampNode
from rig.sim.rtu import PtyRtuServer
from tests.firmware.lampnode_hil import SIM

# (what, request, expected reply; "" = silence), in order: each row sees the state the
# rows before it left. Default holding registers: level 0, doors -9000/9000 (dcd8/2328),
# cone 3000 (0bb8), speed 4000 (0fa0), accel 20000 (4e20), unit 1, baud code 4, limits
# doors -9000..9000, cone 0..6000 (1770).
FRAMES = [
    ("read all holding", "01030000001ac401",
     "0103340000dcd82328dcd823280bb800000fa04e200000000000000000000100040000dcd82328dcd82328dcd82328dcd82328000017700fb0"),
    ("read 126 (too many)", "01030000007ec5ea",
     "0183030131"),
    ("read past the end", "01030019000215cc",
     "018302c0f1"),
    ("read count 0", "010400000000f00a",
     "0184030301"),
    ("commit 0 refused", "01060009000059c8",
     "0186030261"),
    ("motor_speed 0 refused", "010600070000380b",
     "0186030261"),
    ("reserved non-zero refused", "0106000f00017809",
     "0186030261"),
    ("reserved zero accepted", "0106000f0000b9c9",
     "0106000f0000b9c9"),
    ("write-multiple", "011000000002040001000223ae",
     "01100000000241c8"),
    ("write-multiple all or nothing", "011000070002040000ffffb3f9",
     "0190030c01"),
    ("control reads back 0", "0106000c0002c808",
     "0106000c0002c808"),
    ("control out of range", "0106000c00104805",
     "0186030261"),
    ("unknown function", "0105000000ff004a65",
     "0185018350"),
    ("unit id out of range", "0106000d00f8198b",
     "0186030261"),
    ("baud code out of range", "0106000e0006680b",
     "0186030261"),
    ("inverted limits in one write", "0110001000020417700000f6cc",
     "0190030c01"),
    ("byte count mismatch", "0110000000020300ffb794",
     "0190030c01"),
    ("read back after all that", "01030000001ac401",
     "010334000100022328dcd823280bb800000fa04e200000000000000000000100040000dcd82328dcd82328dcd82328dcd82328000017700b4a"),
    ("broadcast write: no reply", "000600000100898b",
     ""),
    ("broadcast took effect", "010300000001840a",
     "0103020100b9d4"),
    ("foreign unit: no reply", "0203000000018439",
     ""),
    ("cone_hi 1000", "0106001903e858b3",
     "0106001903e858b3"),
    ("cone_lo 5000 > cone_hi refused", "010600181388049b",
     "0186030261"),
    ("cone_sp 3000", "010600050bb89e89",
     "010600050bb89e89"),
    ("commit 1", "0106000900019808",
     "0106000900019808"),
    ("targets: cone clamped to 1000", "0104000d0007200b",
     "01040e0001010000022328dcd8232803e81977"),
    ("faults: setpoint_clamped", "010400060001d1cb",
     "0104020040b8c0"),
    ("commit 2, then limits restored, one FC16", "0110000900112200020000000000000001000400"
     "00dcd82328dcd82328dcd82328dcd8232800001770484d",
     "011000090011d007"),
    ("commit 2 used the limits before the request", "0104000d0007200b",
     "01040e0002010000022328dcd8232803e81cb4"),
    ("commit 3", "01060009000319c9",
     "01060009000319c9"),
    ("commit 3 uses the new limits", "010400130001c00f",
     "0104020bb8be72"),
    ("FC16 124 registers in 11 bytes", "01100000007c020000be3c",
     "0190030c01"),
    ("FC08 sub-function 0 echoes", "010800001234ed7c",
     "010800001234ed7c"),
    ("FC08 sub-function 1 unsupported", "010800010000b1cb",
     "01880187c0"),
    ("short FC03", "01030000001984",
     "0183030131"),
    ("FC01 no coils", "010100000001fdca",
     "0181018190"),
    ("an exception response is not a request", "018302c0f1",
     ""),
    ("broadcast read: no reply", "00030000000185db",
     ""),
    ("bad CRC: no reply", "01030000001a0000", ""),
]

READ_LEVEL = "010300000001840a"  # read holding 0 (level_sp, 0x0100 by now)
LEVEL_REPLY = "0103020100b9d4"
FC16_124 = "0110" "0000" "007c" "f8" + "00" * 248 + "1b4b"  # 257 bytes

# Frames in parts, written with a silence (50 ms ≫ t3.5) between the parts. Each row gives
# the same reply whether or not the receiver saw the silence (a process on a loaded machine
# may read both parts at once), so no row depends on scheduling.
PARTS = [
    ("noise before a frame", ["ff" + READ_LEVEL], LEVEL_REPLY),
    ("noise that looks like a unit id", ["0000" + READ_LEVEL], LEVEL_REPLY),
    ("partial frame, silence, a frame", ["010300", READ_LEVEL], LEVEL_REPLY),
    ("partial frame run into a frame", ["010300" + READ_LEVEL], LEVEL_REPLY),
    ("FC16 of 124 registers: 257 bytes, no frame", [FC16_124], ""),
    ("the line recovers", [READ_LEVEL], LEVEL_REPLY),
]


def exchange(port: serial.Serial, parts: list[bytes], wait: float) -> str:
    """Write the parts with a silence between them; what came back within ``wait`` [s]."""
    port.reset_input_buffer()
    for k, part in enumerate(parts):
        if k:
            time.sleep(0.05)
        port.write(part)
    deadline = time.monotonic() + wait
    while not port.in_waiting and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.02)  # the rest of the reply
    return port.read(port.in_waiting).hex()


def good_crc(frame: bytes) -> bool:
    return FramerRTU.compute_CRC(frame[:-2]).to_bytes(2, "big") == frame[-2:]


def test_hand_written_frames_carry_good_crcs():
    """The tables themselves: every request (but the bad-CRC one) and reply is well formed."""
    for what, request, reply in FRAMES:
        assert good_crc(bytes.fromhex(request)) == (what != "bad CRC: no reply"), what
        assert not reply or good_crc(bytes.fromhex(reply)), what
    assert len(bytes.fromhex(FC16_124)) == 257 and good_crc(bytes.fromhex(FC16_124))
    for reply in (LEVEL_REPLY, READ_LEVEL):
        assert good_crc(bytes.fromhex(reply))


@pytest.fixture(params=["python", "firmware"])
def node_port(request):
    """A serial port to a fresh node with unit 1 and default settings."""
    if request.param == "python":
        srv = PtyRtuServer({1: LampNode(1)}, pace=False).start()
        port = serial.Serial(srv.path, 115200, timeout=0.1)
        yield port
        port.close()
        srv.stop()
        return
    if not SIM.exists():
        pytest.skip("firmware/build/lampnode-sim not built (cmake firmware)")
    fw = subprocess.Popen([str(SIM), "--unit", "1"], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = serial.Serial(fw.stdout.readline().split()[1], 115200, timeout=0.1)
        yield port
        port.close()
    finally:
        fw.terminate()
        fw.wait(5)


def test_node_answers_each_frame_with_the_expected_bytes(node_port):
    """Python simulator and firmware alike: every row's reply, byte for byte."""
    rows = [(w, [bytes.fromhex(r)], e) for w, r, e in FRAMES]
    rows += [(w, [bytes.fromhex(p) for p in parts], e) for w, parts, e in PARTS]
    wrong = []
    for what, parts, expected in rows:
        # A reply that is due may wait long on a loaded machine; silence costs 0.3 s.
        got = exchange(node_port, parts, 2.0 if expected else 0.3)
        if got != expected:
            wrong.append(f"{what}: got {got or 'silence'}, expected {expected or 'silence'}")
    assert not wrong, "\n".join(wrong)
    assert sum(bool(e) for _, _, e in rows) >= 35  # replies were due, and came
