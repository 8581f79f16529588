"""Serve the simulated rig of a config for outside tools until interrupted.

`--listen modbus-tcp:127.0.0.1:5020` serves every Modbus lamp node of the [rig] patch on a
pymodbus TCP server; `--listen modbus-rtu:pty` on a pseudo-terminal (its path is printed as
`PTY /dev/pts/N`); `--listen dmx:pty` opens a simulated DMX widget on a pty.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from rig.config import load_config
from rig.errors import ConfigError
from rig.patch import rig_patch


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with a [rig] patch")
    p.add_argument("--listen", action="append", required=True, metavar="URL",
                   help="modbus-tcp:HOST:PORT, modbus-rtu:pty or dmx:pty (repeatable)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated time per wall-clock second (default 1)")
    p.add_argument("--baud", type=int, default=115200, help="RTU line speed for pacing")
    p.add_argument("--no-pace", action="store_true", help="answer RTU at once (no line model)")


def build_nodes(cfg, speed: float) -> dict:  # noqa: ANN001
    from rig.sim.node import LampNode

    nodes: dict[int, LampNode] = {}
    for lp in rig_patch(cfg).lamps.values():
        if lp.kind != "modbus":
            continue
        if lp.unit in nodes:
            raise ConfigError(f"unit {lp.unit} is used on two buses; one simulated line "
                              "needs distinct unit ids", file=cfg.path, where="[rig]")
        nodes[lp.unit] = LampNode(lp.unit, time_scale=speed)
    return nodes


def run(args: argparse.Namespace) -> int:
    cfg = load_config(args.config)
    nodes = build_nodes(cfg, args.speed)
    servers = []
    try:
        for url in args.listen:
            scheme, _, rest = url.partition(":")
            if scheme == "modbus-tcp":
                from rig.sim.tcp import TcpNodeServer
                host, _, port = rest.rpartition(":")
                if not host or not port.isdigit():
                    raise ConfigError("must be modbus-tcp:HOST:PORT", where="--listen", key=url)
                srv = TcpNodeServer(nodes, host, int(port)).start()
                print(f"TCP {srv.url} units {sorted(nodes)}", flush=True)
            elif scheme == "modbus-rtu" and rest == "pty":
                from rig.sim.rtu import PtyRtuServer
                srv = PtyRtuServer(nodes, baud=args.baud, pace=not args.no_pace).start()
                print(f"PTY {srv.path}", flush=True)
                print(f"RTU modbus-rtu:{srv.path}?baud={args.baud} units {sorted(nodes)}",
                      flush=True)
            elif scheme == "dmx" and rest == "pty":
                from rig.sim.dmx import PtyDmxWidget
                srv = PtyDmxWidget().start()
                print(f"DMX dmx:{srv.path}", flush=True)
            else:
                raise ConfigError("must be modbus-tcp:HOST:PORT, modbus-rtu:pty or dmx:pty",
                                  where="--listen", key=url)
            servers.append(srv)
        done = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: done.set())
        try:
            while not done.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
    finally:
        for srv in servers:
            srv.stop()
    print("simulated rig stopped", file=sys.stderr)
    return 0
