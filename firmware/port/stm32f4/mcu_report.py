#!/usr/bin/env python3
"""Size report and budgets of the STM32F405 lamp-node images (run by scripts/mcu-build).

    python3 mcu_report.py ELF... [--measure-stack]

For each ELF: flash (vector table, code, constants, .data's initial values) and static RAM
(.data, .bss) from the section headers, the stack left below the top of the 8 KiB RAM budget,
checked against the budgets (flash <= 32 KiB, RAM <= 8 KiB, the stack >= 2 KiB, and not one
floating-point instruction in the disassembly). With
--measure-stack the first ELF (the emulated board's) is run in QEMU through scripts/mcu-sim,
driven with the requests that need the most stack (the longest reads, writes and echoes, an
EEPROM save, noise), and the high-water mark of its painted stack is read from the console:
it must stay within the stack the linker guarantees. Exit status 1 when a budget is exceeded.
"""

from __future__ import annotations

import argparse
import re
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FLASH_BUDGET = 32 * 1024
RAM_BUDGET = 8 * 1024
STACK_MIN = 2048  # stm32f405.ld
REPO = Path(__file__).resolve().parents[3]


def sections(elf: Path) -> dict[str, tuple[int, int]]:
    """name -> (size, address) from arm-none-eabi-size -A."""
    out = subprocess.run(["arm-none-eabi-size", "-A", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"^(\.\S+)\s+(\d+)\s+(\d+)", line)
        if m:
            found[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    return found


def fp_instructions(elf: Path) -> int:
    """Floating-point (VFP) instructions in the image: their mnemonics all begin with 'v'."""
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    return len(re.findall(r"^\s+[0-9a-f]+:\s+(?:[0-9a-f]{4} ?){1,2}\s+v[a-z]", dis, re.M))


def usage(elf: Path) -> dict[str, int]:
    s = sections(elf)
    size = {k: v[0] for k, v in s.items()}
    # Flash: every section placed in it, and the initial values of .data, copied from it.
    in_flash = sum(n for n, addr in s.values() if 0x08000000 <= addr < 0x08100000)
    flash = in_flash + size.get(".data", 0)
    static_ram = size.get(".data", 0) + size.get(".bss", 0)
    return {"flash": flash, "ram": static_ram, "stack": size.get(".stack", 0),
            "fp": fp_instructions(elf)}


def crc16(data: bytes) -> bytes:
    """CRC-16/MODBUS, low byte first (this tool runs without the rig package)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return struct.pack("<H", crc)


def adu(pdu: bytes, unit: int = 1) -> bytes:
    return bytes([unit]) + pdu + crc16(bytes([unit]) + pdu)


def heavy_requests() -> list[tuple[bytes, int]]:
    """The requests with the deepest paths (longest read, longest write, echo, save, errors),
    each with the length of the reply it must get [bytes] (0: none)."""
    return [
        (adu(bytes([0x03, 0, 0, 0, 26])), 5 + 2 * 26),
        (adu(bytes([0x04, 0, 0, 0, 20])), 5 + 2 * 20),
        (adu(bytes([0x03, 0, 0, 0, 125])), 5),  # exception 02: past the end
        (adu(bytes([0x10, 0, 16, 0, 10, 20]) + struct.pack(">10h", *[-9000, 9000] * 5)), 8),
        (adu(bytes([0x10, 0, 0, 0, 123, 246]) + bytes(246)), 5),  # exception 02
        (adu(bytes([0x08, 0, 0]) + bytes(range(250))), 256),  # longest echo
        (adu(bytes([0x06, 0, 12, 0, 4])), 8),  # control bit2: save settings
        (adu(bytes([0x2B, 0x0E, 1, 0])), 5),  # unknown function: exception 01 after the silence
        (b"\xff\x00noise\x01\x03", 0),
    ]


REPLY_WAIT = 10.0  # [s] of host time for one reply: QEMU's virtual time lags a busy host's
ATTEMPTS = 3  # a request split by the emulated line is noise to the node: sent again


def exchange(line, req: bytes, n_reply: int) -> None:
    """Write one request and read its whole reply, so that the next request reaches the node
    only after this one is done (a request written while the node still takes the last one
    runs into it: the report once counted 6 requests of 8 that way). On a busy host QEMU can
    hand the node a long request with a gap wider than the frame silence inside it; the node
    then drops both pieces (bad CRC) and says nothing, and the request is sent again."""
    if n_reply == 0:  # noise: no reply; the node discards it after the silence
        line.write(req)
        time.sleep(0.2)
        return
    got = b""
    for _ in range(ATTEMPTS):
        line.reset_input_buffer()
        line.write(req)
        got, deadline = b"", time.monotonic() + REPLY_WAIT
        while len(got) < n_reply and time.monotonic() < deadline:
            got += line.read(n_reply - len(got))
        if len(got) == n_reply and got[1] & 0x7F == req[1]:
            return
        time.sleep(0.5)  # whatever is left of the exchange arrives and is flushed
    raise SystemExit(f"mcu_report: request {req[:2].hex()}... got the reply {got.hex()!r}, "
                     f"not {n_reply} bytes answering function {req[1]:#04x}, {ATTEMPTS} times")


def measure_stack(elf: Path) -> int:
    """Run the ELF in QEMU, send heavy_requests(), return the stack high-water mark [bytes]."""
    import serial  # pyserial: a test dependency

    with tempfile.TemporaryDirectory() as tmp:
        sim = subprocess.Popen(
            [sys.executable, str(REPO / "scripts" / "mcu-sim"), "--elf", str(elf),
             "--eeprom", str(Path(tmp) / "ee.bin")],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            path = sim.stdout.readline().split()[1]
            with serial.Serial(path, 115200, timeout=1.0) as line:
                for req, n_reply in heavy_requests():
                    exchange(line, req, n_reply)
            sim.stdin.write("status\n")
            sim.stdin.flush()
            status = sim.stdout.readline()
        finally:
            sim.terminate()
            sim.wait(10)
    m = re.search(r"requests=(\d+).* stack_used=(\d+)", status)
    if not m or int(m.group(1)) < len(heavy_requests()) - 1:  # all but the noise, answered
        raise SystemExit(f"mcu_report: the node did not take the requests: {status!r}")
    return int(m.group(2))


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("elf", nargs="+", type=Path)
    p.add_argument("--measure-stack", action="store_true")
    a = p.parse_args(argv)
    ok = True
    print(f"{'image':<22} {'flash':>14} {'static RAM':>14} {'stack space':>12} {'FP instr':>9}")
    for elf in a.elf:
        u = usage(elf)
        ram_total = u["ram"] + u["stack"]
        print(f"{elf.name:<22} {u['flash']:>7} / {FLASH_BUDGET} {u['ram']:>7} / {RAM_BUDGET}"
              f" {u['stack']:>12} {u['fp']:>9}")
        ok &= u["flash"] <= FLASH_BUDGET and ram_total <= RAM_BUDGET and u["stack"] >= STACK_MIN
        ok &= u["fp"] == 0  # no floating point anywhere in the image, core or port
    if a.measure_stack:
        used = measure_stack(a.elf[0])
        fits = used <= STACK_MIN
        print(f"stack high-water mark ({a.elf[0].name} in QEMU, heaviest requests): {used} bytes"
              f" of the {STACK_MIN} guaranteed: {'ok' if fits else 'OVER'}")
        ok &= fits
    print("budgets: " + ("met" if ok else "EXCEEDED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
