"""Benchmark: apply a 24-lamp cue over Modbus RTU at 115200 baud to simulated lamp nodes.

Method. The 24 nodes share one RTU line served by `rig sim --listen modbus-rtu:pty` in a
separate process. A pseudo-terminal has no line timing, so the simulator models the line
(rig/sim/rtu.py): each frame of n bytes occupies it for n·10/baud (8N1), frames are
separated by the inter-frame silence t3.5 (1.75 ms above 19200 baud, Modbus over Serial Line
v1.02 §2.5.1.1), and a reply is written to the pty only when its last byte would have
arrived. The client side (rig/devices/modbus.py) also keeps t3.5 before each request. So the
measured time cannot beat a real line; what it adds over the line is our overhead.

Lower bound, per transaction: (request bytes + reply bytes)·10/baud + 2·t3.5, summed over the
requests the apply made (identify, staged write, read-back, commit, state read: all needed
to verify), with the bytes counted on the client's wire. The baseline in the same run writes
one register per request (FC06) and reads each back on its own.

Run: python benchmarks/apply.py [--lamps 24] [--repeat 2]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig.apply import Options, apply_settings  # noqa: E402
from rig.config import load_config  # noqa: E402
from rig.report import table  # noqa: E402
from rig.settings import parse_settings  # noqa: E402

BAUD = 115200


def make_config(n: int, path: Path) -> None:
    parts = []
    for i in range(n):
        x, y = (i % 6) - 2.5, (i // 6) - 1.5
        parts.append(textwrap.dedent(f"""
            [[lamps]]
            name = "L{i + 1:02d}"
            position = [{x:.1f}, {y:.1f}, 4.0]
            aim = [0.0, 0.0, -1.0]
            intensity_cd = 5000.0
            concentration = 8.0
            cone_deg = 30.0
            doors_deg = {{ x_min = -40.0, x_max = 40.0, y_min = -40.0, y_max = 40.0 }}
            level = 0.5
            """))
    parts.append('\n[[targets]]\nname = "floor"\nposition = [0.0, 0.0, 0.0]\n')
    parts.append("\n[rig]\nfade_ms = 0\nmotor_speed = 30000\nmotor_accel = 60000\n"
                 "timeout_s = 10.0\n")
    for i in range(n):
        parts.append(textwrap.dedent(f"""
            [[rig.lamps]]
            lamp = "L{i + 1:02d}"
            bus = "modbus-rtu:/dev/ttyUSB0?baud={BAUD}"
            unit = {i + 1}
            doors = {{ steps_per_deg = 100.0, offset = 0, min = -9000, max = 9000 }}
            cone = {{ steps_per_deg = 100.0, offset = 0, min = 0, max = 6000 }}
            """))
    path.write_text("".join(parts), encoding="utf-8")


def cue(n: int, k: int) -> dict:
    return {f"L{i + 1:02d}": {"level": round(0.2 + 0.03 * ((i + k) % 20), 4),
                              "cone_deg": 15.0 + (i + k) % 25,
                              "doors_deg": {"x_min": -20.0 - (i % 7), "x_max": 25.0,
                                            "y_min": -30.0, "y_max": 10.0 + (i + k) % 9}}
            for i in range(n)}


def bound_s(requests: int, bytes_out: int, bytes_in: int) -> float:
    gap = 1.75e-3 if BAUD > 19200 else 35.0 / BAUD
    return (bytes_out + bytes_in) * 10.0 / BAUD + 2 * gap * requests


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lamps", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cfg_path = Path(tmp) / "rig24.toml"
        make_config(args.lamps, cfg_path)
        cfg = load_config(cfg_path)
        sim = subprocess.Popen([sys.executable, "-m", "rig.cli", "sim", str(cfg_path),
                                "--listen", "modbus-rtu:pty", "--speed", "1000",
                                "--baud", str(BAUD)], stdout=subprocess.PIPE, text=True,
                               stderr=subprocess.DEVNULL,
                               cwd=ROOT)
        try:
            sim.stdout.readline()
            url = sim.stdout.readline().split()[1]
            rows, times = [], {}
            for k in range(args.repeat):
                for label, per_reg in (("batched: FC16 block + read-back", False),
                                       ("one write per register (FC06)", True)):
                    st = parse_settings({"lamps": cue(args.lamps, 2 * k + per_reg)}, "<cue>",
                                        cfg.scene)
                    res = apply_settings(cfg.patch, cfg.scene, st,
                                         Options(backends=(url,), per_register=per_reg,
                                                 wait=False))
                    if not res.success:
                        raise SystemExit(f"apply failed: {res.message}")
                    s = next(iter(res.stats.values()))
                    lb = bound_s(s.requests, s.bytes_out, s.bytes_in)
                    times.setdefault(label, []).append((res.wire_s, lb, s))
            base = statistics.median(t for t, _, _ in times["batched: FC16 block + read-back"])
            for label, runs in times.items():
                t = statistics.median(r[0] for r in runs)
                lb = statistics.median(r[1] for r in runs)
                s = runs[-1][2]
                rows.append([label, f"{s.requests}", f"{s.bytes_out}", f"{s.bytes_in}",
                             f"{1e3 * lb:.1f}", f"{1e3 * t:.1f}", f"{t / lb:.2f}",
                             f"{t / base:.2f}"])
        finally:
            sim.terminate()
            sim.wait(5)
    import os
    print(f"{args.lamps}-lamp cue over Modbus RTU at {BAUD} baud to simulated nodes "
          f"(median of {args.repeat}; line modelled by the simulator, see docstring; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(table(["strategy", "requests", "bytes out", "bytes in", "bound ms", "measured ms",
                 "measured/bound", "time vs batched"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
