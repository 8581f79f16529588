"""The firmware's ports, host and STM32F405 (in QEMU), through their own peripherals: an
independent RTU master (mbpoll), the PWM register, the fuzz corpus replayed over the line
(so the port's byte path, not only the core, gets the fuzz inputs), and the MCU's budgets."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from rig.sim.rtu import crc16, with_crc  # the Python simulator's, not the firmware's
from tests.firmware.lampnode_hil import MCU_ELF, REGISTERS, REPO, missing

CORPUS = REPO / "firmware" / "fuzz" / "corpus"
MAX_CORPUS_FILES = 40  # keeps the replay bounded (a few seconds) however the corpus grows
#: on the emulated MCU each silence is waited out in the node's own time, about 5 times the
#: wall clock's: 40 files took 82 s there; the first 16 keep its byte path fuzzed in ~30 s
MAX_CORPUS_FILES_MCU = 16
EEPROM_IMAGE_SIZE = 38  # include/lampnode/eeprom.h


def mbpoll(path: str, unit: int, *args: str, write: tuple[str, ...] = ()
           ) -> subprocess.CompletedProcess:
    # -o 10 (mbpoll's longest reply timeout; a later -o in args wins): an emulated MCU on a
    # loaded host can take seconds to answer (its virtual time ran at 0.02-0.33 of the wall's)
    return subprocess.run(["mbpoll", "-m", "rtu", "-b", "115200", "-P", "none", "-a", str(unit),
                           "-o", "10", "-1", *args, path, *write],
                          capture_output=True, text=True, timeout=60)


needs_mbpoll = pytest.mark.skipif(shutil.which("mbpoll") is None,
                                  reason="mbpoll is not installed (scripts/test installs it)")


@needs_mbpoll
def test_mbpoll_reads_and_writes_the_node(start_sim):
    sim = start_sim("--serial", str(0x12345678), unit=5)
    sim.client.close()  # the pty is one line: one master at a time
    out = mbpoll(sim.path, 5, "-t", "3", "-r", "1", "-c", "5")  # input registers 0..4
    assert out.returncode == 0, out.stderr
    got = [int(v) for v in re.findall(r"^\[\d+\]:\s+(-?\d+)", out.stdout, re.M)]
    assert got == [0x4C4E, 0x0100, REGISTERS["regmap_version"], 0x1234, 0x5678]
    wrote = mbpoll(sim.path, 5, "-t", "4", "-r", "7", write=("321",))  # holding 6 = fade_ms
    assert wrote.returncode == 0, wrote.stderr
    assert sim.client.connect()
    assert sim.hr("fade_ms") == [321]
    sim.client.close()
    silent = mbpoll(sim.path, 6, "-t", "3", "-r", "1", "-c", "1", "-o", "0.3")
    assert not re.search(r"^\[1\]:", silent.stdout, re.M)  # another unit id: no answer
    assert sim.client.connect()


def test_pwm_duty_follows_the_square_law(start_sim):
    """The duty the port puts out (on the MCU read back from TIM3's compare register) is
    level^2 / 65535 (firmware/README.md, dimmer)."""
    sim = start_sim()
    for level in (30000, 65535, 1):
        sim.write("level_sp", level)
        sim.write("commit", level)
        sim.wait_until(lambda lv=level: sim.ir("level_out")[0] == lv, 2.0, "the level")
        expected = level * level // 65535  # 13733, 65535, 0
        sim.wait_until(lambda ex=expected: int(sim.status_fields()["duty"]) == ex, 1.0,
                       f"duty {expected}")


def silence(sim, seconds: float) -> None:  # noqa: ANN001
    """A silence on the line of ``seconds`` [s] of the node's own time after what was written
    has reached it. The status query is the barrier: both simulators forward the line's bytes
    before (lampnode-sim: in the same pass) or as they answer it. On the emulated MCU a wall
    clock sleep is no silence: QEMU's virtual time ran at 2-33 % of the wall clock on a busy
    host, so 0.1 s of wall time was as little as 2 ms on the node, under its 20 ms."""
    sim.control("status")
    sim.sleep(seconds)


def test_a_silence_inside_a_request_splits_it(start_sim):
    """A request cut by a silence longer than the one that ends a frame (t3.5 = 1.75 ms on the
    host, 20 ms on the emulated line) is two pieces of noise: no answer; whole, it is."""
    sim = start_sim()
    req = with_crc(bytes([1, 0x04, 0, 0, 0, 1]))  # unit 1: read input register 0 (device_id)
    sim.client.close()
    with serial.Serial(sim.path, 115200, timeout=0.4) as line:
        line.write(req[:4])
        line.flush()
        silence(sim, 0.1)  # 5 times the MCU's 20 ms, 57 times the host's 1.75 ms
        line.write(req[4:])
        assert line.read(16) == b""
        line.write(req)
        line.timeout = 30.0  # the answer: on a loaded host the emulated MCU takes its time
        reply = line.read(7)
    assert reply[:3] == bytes([1, 0x04, 2]) and reply[3:5] == bytes([0x4C, 0x4E])
    assert crc16(reply) == 0
    assert sim.client.connect()


def corpus_ops(data: bytes) -> tuple[bytes | None, list[tuple[str, bytes | float]]]:
    """A fuzz input (format: firmware/fuzz/fuzz_rtu.c) as (EEPROM image or None, ops):
    ("feed", bytes), ("wait", seconds) or ("adu", bytes with unit and CRC)."""
    flags, i, ops = data[0], 1, []
    image = None
    if flags & 4 and len(data) >= 1 + EEPROM_IMAGE_SIZE:
        image = data[1:1 + EEPROM_IMAGE_SIZE]
        i += EEPROM_IMAGE_SIZE + (20 if len(data) >= 1 + EEPROM_IMAGE_SIZE + 20 else 0)
    while i < len(data):
        h = data[i]
        i += 1
        n, op = h >> 2, h & 3
        if op in (0, 3):
            chunk = data[i:i + n + 1]
            i += len(chunk)
            if op == 0:
                ops.append(("feed", chunk))
            else:
                unit = 0 if n & 1 else 1
                ops.append(("adu", with_crc(bytes([unit]) + chunk[:253])))
        else:
            ops.append(("wait", n * 100e-6 if op == 1 else (n % 17) * 1e-3))
    return image, ops


def reply_length(head: bytes) -> int | None:
    """The length [bytes] of a Modbus RTU reply from its first three bytes (the spec's rule:
    an exception 5; FC03/04 3 + byte count + 2; FC06/08/16 8), None for another code."""
    fc = head[1]
    if fc & 0x80:
        return 5
    if fc in (3, 4):
        return 5 + head[2] if len(head) > 2 else None
    return 8 if fc in (6, 8, 16) else None


def split_frames(stream: bytes) -> list[bytes]:
    """Cut what the node sent into frames: each must be 5..256 bytes, carry unit 1 and a good
    CRC (the fuzz target's invariants), or the stream is not a sequence of frames.

    The length comes from the reply's own header, not from the first length whose CRC
    residue is zero: a frame whose last CRC byte is 0x00 (1 in 256) has a zero residue one
    byte short too, and the shortest match cut it there (seen once on the MCU)."""
    frames, k = [], 0
    while k < len(stream):
        n = reply_length(stream[k:k + 3]) if len(stream) - k >= 2 else None
        if n is None:  # a code the rule does not know: the first CRC-valid length
            n = next((m for m in range(5, min(256, len(stream) - k) + 1)
                      if crc16(stream[k:k + m]) == 0), None)
        if (n is None or stream[k] != 1 or k + n > len(stream)
                or crc16(stream[k:k + n]) != 0):
            raise AssertionError(f"not a reply frame at byte {k}: {stream[k:].hex()}")
        frames.append(stream[k:k + n])
        k += n
    return frames


#: the request that ends a replay (unit 1: read input register 0, device_id) and its reply
SENTINEL = with_crc(bytes([1, 0x04, 0, 0, 0, 1]))
SENTINEL_REPLY = with_crc(bytes([1, 0x04, 2, 0x4C, 0x4E]))


def replay(sim, ops) -> bytes:  # noqa: ANN001
    """Send a corpus program down the node's line (silence around each ADU, as the fuzz
    target does: longer than the widest frame silence of either port, in the node's own time);
    return the replies. The program ends with SENTINEL, whose reply (taken off) is the last:
    every reply before it has come, however late (the node answers in order)."""
    sim.client.close()
    got = b""
    with serial.Serial(sim.path, 115200, timeout=0) as line:
        quiet = False  # the line has been silent since the last ADU's trailing silence
        for kind, arg in ops:
            if kind == "wait":
                time.sleep(arg)
                continue
            if kind == "adu" and not quiet:
                silence(sim, 0.03)
            line.write(arg)
            line.flush()
            quiet = kind == "adu"
            if quiet:
                silence(sim, 0.03)
            got += line.read(4096)
        silence(sim, 0.03)  # ends what the program left unfinished (the sentinel is whole)
        line.write(SENTINEL)
        line.timeout = 30.0
        while not got.endswith(SENTINEL_REPLY):
            more = line.read(max(1, line.in_waiting))
            assert more, f"no reply to the sentinel in 30 s; the node sent {got.hex()}"
            got += more
    assert sim.client.connect()
    return got[:-len(SENTINEL_REPLY)]


@pytest.mark.skipif(not CORPUS.is_dir(), reason="no fuzz corpus")
def test_fuzz_corpus_replayed_over_the_line(start_sim, tmp_path):
    plain = start_sim()
    files = sorted(p for p in CORPUS.iterdir() if p.is_file())
    files = files[:MAX_CORPUS_FILES_MCU if plain.mcu else MAX_CORPUS_FILES]
    assert files, "the corpus is empty"
    replies = 0
    for f in files:
        image, ops = corpus_ops(f.read_bytes())
        sim = plain
        if image is not None:  # the input's EEPROM image, loaded by the port at start-up
            ee = tmp_path / f"{f.name}.eeprom"
            ee.write_bytes(image)
            sim = start_sim("--eeprom", str(ee))
        replies += len(split_frames(replay(sim, ops)))
        # Still alive and listening: a request right after the program is answered.
        assert sim.ir("device_id") == [REGISTERS["device_id"]], f.name
        if sim.mcu:
            fields = sim.status_fields()
            assert fields["rx_dropped"] == "0", (f.name, fields)  # no byte lost in the port
    assert replies > 0  # the corpus reached the request handlers


@pytest.mark.skipif(missing("mcu") is not None, reason=str(missing("mcu")))
@pytest.mark.alone
def test_mcu_budgets_and_stack_high_water_mark():
    """scripts/mcu-build's checks, here too: flash <= 32 KiB, RAM <= 8 KiB, and the painted
    stack's high-water mark after the heaviest requests within the 2 KiB the linker keeps."""
    report = REPO / "firmware" / "port" / "stm32f4" / "mcu_report.py"
    board = MCU_ELF.with_name("lampnode-board.elf")
    out = subprocess.run([sys.executable, str(report), str(MCU_ELF), str(board),
                          "--measure-stack"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "budgets: met" in out.stdout
    used = int(re.search(r"stack high-water mark .*: (\d+) bytes", out.stdout).group(1))
    assert 256 < used <= 2048, out.stdout  # it did run requests (a bare loop uses ~300)
    for line in out.stdout.splitlines()[1:3]:
        name, flash, _, flash_budget, ram, _, ram_budget, stack, fp = line.split()
        assert int(flash) <= int(flash_budget) == 32768 and int(ram) + int(stack) <= 8192
        assert fp == "0", name


def test_mcu_report_fails_an_image_over_budget(tmp_path):
    """The budget check can fail: an ELF over 32 KiB, with floating point, is refused."""
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc is not installed (scripts/test installs it)")
    src = tmp_path / "big.c"
    src.write_text("const unsigned char blob[40000] = {1};\n"
                   "float f(float a, float b); float f(float a, float b) { return a * b; }\n"
                   "void Reset_Handler(void); void Reset_Handler(void) { for (;;) {} }\n")
    elf = tmp_path / "big.elf"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-nostdlib", "-O1",
                    "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
                    "-Wl,--section-start=.text=0x08000000", "-o", str(elf), str(src)],
                   check=True, capture_output=True)
    report = Path(REPO / "firmware" / "port" / "stm32f4" / "mcu_report.py")
    out = subprocess.run([sys.executable, str(report), str(elf)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 1 and "EXCEEDED" in out.stdout, out.stdout
    row = out.stdout.splitlines()[1].split()
    assert int(row[1]) > 32768 and int(row[-1]) >= 1, out.stdout  # over size, and has a vmul


@pytest.mark.skipif(missing("mcu") is not None, reason=str(missing("mcu")))
@pytest.mark.alone
@pytest.mark.parametrize("what", ["symlink", "directory", "no such directory"])
def test_mcu_sim_refuses_an_eeprom_path_that_is_not_a_file(tmp_path, what):
    """As lampnode-sim (tests/firmware/test_eeprom_path.py): one line, exit 2, PATH untouched."""
    target = tmp_path / "real.eeprom"
    target.write_bytes(b"precious")
    path = tmp_path / "ee"
    if what == "symlink":
        path.symlink_to(target)
    elif what == "directory":
        path.mkdir()
    else:
        path = tmp_path / "missing" / "ee"
    p = subprocess.run([sys.executable, str(REPO / "scripts" / "mcu-sim"), "--eeprom", str(path)],
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and not p.stdout
    assert len(p.stderr.strip().splitlines()) == 1 and str(path) in p.stderr, p.stderr
    assert target.read_bytes() == b"precious"
    assert path.is_symlink() if what == "symlink" else True
