"""Serve the simulated rig of a config for outside tools until interrupted.

`--listen sacn:127.0.0.1` and `--listen artnet:127.0.0.1` (`HOST:PORT`; port 0: any free
port) receive network DMX for the fixture lamps patched on those universes (rig/sim/
netdmx.py: pan/tilt slew, zoom travel) and print a `RECV` line per change of a universe.
`--listen modbus-tcp:127.0.0.1:5020` serves every Modbus lamp node of the [rig] patch over
Modbus TCP (port 0: any free port, printed); `--listen modbus-rtu:pty` on a pseudo-terminal
(its path is printed as `PTY /dev/pts/N`); `--listen dmx:pty` opens a simulated DMX widget
on a pty. A host that is not a loopback address (e.g. 0.0.0.0, every interface) is refused
unless `--allow-remote` is given: anyone who reaches it can drive the simulated rig.

`--fault "unit=1 drop_replies=3"` (repeatable) sets faults on a served node before it
serves (the fields of rig/sim/fault_spec.py; `drop_rate` is seeded by `--seed`);
`--control 127.0.0.1:5021` serves a JSON API on loopback (rig/sim/control.py) that reads
every unit's state and sets faults at run time through the same parser, as do commands on
stdin (rig/sim/stdin.py); `--log traffic.jsonl` writes every request and reply as JSON
lines (rig/sim/traffic.py). `--token TOKEN` makes the control API ask every request for
`Authorization: Bearer TOKEN`; without one it binds loopback only. `--token-file PATH` (its
first line) or the environment's `LAMPRIG_SIM_TOKEN` give the same token without showing it
in `ps` (a command line is readable by every user of the host). `--firmware PATH` serves
the lamp nodes by the firmware simulator (lampnode-sim) behind the same faults
(rig/sim/firmware.py).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import TYPE_CHECKING, Any

from rig.config import load_config
from rig.errors import ConfigError
from rig.interrupts import held
from rig.patch import rig_patch
from rig.tokenfile import read_token_file

if TYPE_CHECKING:
    from rig.config import Config
    from rig.sim.node import LampNode

#: the environment variable that may hold the control API's token (keeps it out of `ps`)
TOKEN_ENV = "LAMPRIG_SIM_TOKEN"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML) with a [rig] patch")
    p.add_argument("--listen", action="append", required=True, metavar="URL",
                   help="modbus-tcp:HOST:PORT, modbus-rtu:pty, dmx:pty, sacn:HOST[:PORT] or "
                        "artnet:HOST[:PORT] (repeatable)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a modbus-tcp host that is not loopback (reachable from the "
                        "network)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated time per wall-clock second (default 1)")
    p.add_argument("--baud", type=int, default=115200, help="RTU line speed for pacing")
    p.add_argument("--no-pace", action="store_true", help="answer RTU at once (no line model)")
    p.add_argument("--truth", metavar="TOML", help="the physical truth the simulated "
                   "[[rig.sensors]] read (default: the config itself)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the sensors' noise and of every --fault drop_rate")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help='faults of one unit, e.g. "unit=1 drop_replies=3" or "unit=2 '
                        'stall=cone" (repeatable; fields: docs/hil.md)')
    p.add_argument("--control", metavar="HOST:PORT", help="serve the JSON control API "
                   "(GET /units, POST /units/ID/faults, POST /units/ID/reconnect) on this "
                   "loopback address (port 0: any free port)")
    p.add_argument("--log", metavar="JSONL", help="write every request and reply as JSON "
                   "lines to this file")
    p.add_argument("--token", metavar="TOKEN", help="the control API asks every request for "
                   "'Authorization: Bearer TOKEN' (needed to bind it beyond loopback)")
    p.add_argument("--token-file", metavar="PATH", help="read the control API's token from the "
                   "first line of this file (unlike --token, not visible in ps); or set "
                   f"{TOKEN_ENV}")
    p.add_argument("--firmware", metavar="PATH", help="serve the lamp nodes by this firmware "
                   "simulator (firmware/build/lampnode-sim) instead of the Python nodes")


def control_token(args: argparse.Namespace) -> str | None:
    """The control API's token: ``--token``, else the first line of ``--token-file``, else
    ``$LAMPRIG_SIM_TOKEN`` (only with --control: an exported variable is no mistake), else
    None. One line for both flags at once, a flag without --control, an unreadable or
    empty file, or an empty token."""
    token_file = getattr(args, "token_file", None)
    if args.token is not None and token_file is not None:
        raise ConfigError("give one of --token and --token-file, not both", where="--token")
    if token_file is not None:
        if not args.control:
            raise ConfigError("is for the control API: give --control HOST:PORT too",
                              where="--token-file", key=token_file)
        return read_token_file(token_file)
    if args.token is not None:
        if not args.control:
            raise ConfigError("is for the control API: give --control HOST:PORT too",
                              where="--token")
        return args.token
    env = os.environ.get(TOKEN_ENV)
    if env is not None and args.control:
        if not env.strip():
            raise ConfigError("must not be empty", where=f"environment {TOKEN_ENV}")
        return env.strip()
    return None


def build_nodes(cfg: Config, speed: float) -> dict[int, LampNode]:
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


def firmware_nodes(nodes: dict, args: argparse.Namespace, servers: list) -> dict:
    """With --firmware: the lamp units served by one firmware simulator instead (its line
    appended to ``servers`` to be stopped); one line when it cannot start."""
    if not args.firmware:
        return nodes
    from rig.sim.firmware import FirmwareError, start_firmware

    if args.speed != 1.0:
        raise ConfigError("the firmware simulator runs in real time; leave --speed at 1",
                          where="--firmware", key=args.firmware)
    if not nodes:
        raise ConfigError("the patch has no Modbus lamp node for the firmware to be",
                          where="--firmware", key=args.firmware)
    try:
        line, fw = start_firmware(args.firmware, sorted(nodes), args.baud)
    except FirmwareError as exc:
        raise ConfigError(str(exc), where="--firmware", key=args.firmware) from None
    servers.append(line)
    return dict(fw)


def transports(listen: list[str]) -> set[str]:
    """The kinds of Modbus line the --listen URLs serve ("rtu", "tcp")."""
    kinds = {"modbus-rtu": "rtu", "modbus-tcp": "tcp"}
    return {kinds[u.partition(":")[0]] for u in listen if u.partition(":")[0] in kinds}


def apply_faults(specs: list[str], injector: Any) -> None:
    """Parse every --fault (all before any is set) and set them on the served nodes;
    a one-line ConfigError naming the spec when one is unusable."""
    from rig.sim.fault_spec import FaultSpecError, parse_fault

    parsed = []
    for text in specs:
        try:
            spec = parse_fault(text)
            parsed.append((spec.unit, injector.check(spec.unit, spec.fields)))
        except FaultSpecError as exc:
            raise ConfigError(str(exc), where="--fault", key=text) from None
    for unit, fields in parsed:
        injector.set(unit, fields)


def open_log(path: str | None) -> Any:
    """The --log TrafficLog (None without --log); one line when it cannot be written."""
    if path is None:
        return None
    from rig.outfile import check_data_name
    from rig.sim.traffic import TrafficLog

    check_data_name(path, "--log", "JSON Lines")

    try:
        return TrafficLog(path)
    except OSError as exc:
        raise ConfigError(f"cannot write the traffic log: {exc.strerror or exc}",
                          where="--log", key=path) from None


def start_control(target: str, injector: Any, token: str | None, widgets: list
                  ) -> tuple[Any, list[str]]:
    """The started --control server and its line; beyond loopback only with a --token
    (one line otherwise)."""
    from rig.sim.control import ControlServer
    from rig.sim.tcp import listen_address

    try:
        addr = listen_address(target)
    except ValueError as exc:
        raise ConfigError(str(exc).replace("modbus-tcp:", ""), where="--control",
                          key=target) from None
    if token is not None and not token.strip():
        raise ConfigError("must not be empty", where="--token")
    if not addr.loopback and token is None:
        raise ConfigError(f"'{addr.host}' is not a loopback address: the control API sets "
                          "faults on every node; give --token TOKEN (or --token-file PATH) "
                          "to serve it there",
                          where="--control", key=target)
    try:
        srv = ControlServer(injector, addr.host, addr.port, token, widgets).start()
    except OSError as exc:
        raise ConfigError(f"cannot listen on {addr.host}:{addr.port}: "
                          f"{exc.strerror or exc}", where="--control", key=target) from None
    return srv, [f"CONTROL {srv.url}"]


def start_tcp(url: str, nodes: dict, allow_remote: bool, log: Any = None
              ) -> tuple[Any, list[str]]:
    """A started TCP server for ``url`` and the line that announces it; a one-line
    ConfigError when it cannot listen."""
    from rig.sim.tcp import TcpNodeServer, listen_address

    try:
        addr = listen_address(url.partition(":")[2])
    except ValueError as exc:
        raise ConfigError(str(exc), where="--listen", key=url) from None
    if not addr.loopback:
        if not allow_remote:
            raise ConfigError(f"'{addr.host}' is not a loopback address: the simulated rig "
                              "would be reachable from the network; pass --allow-remote "
                              "to serve it there", where="--listen", key=url)
        print(f"rig: warning: serving the simulated rig on {addr.host}:{addr.port}, "
              "reachable from the network", file=sys.stderr)
    try:
        srv = TcpNodeServer(nodes, addr.host, addr.port, log=log).start()
    except OSError as exc:
        raise ConfigError(f"cannot listen on {addr.host}:{addr.port}: "
                          f"{exc.strerror or exc}", where="--listen", key=url) from None
    return srv, [f"TCP {srv.url} units {sorted(nodes)}"]


def start_net_dmx(url: str, cfg: Config, args: argparse.Namespace) -> tuple[Any, list[str]]:
    """A started sACN / Art-Net receiver for ``url`` (loopback unless --allow-remote)."""
    import ipaddress

    from rig.sim.netdmx import receivers_for

    host = url.partition(":")[2].rpartition(":")[0] or url.partition(":")[2]
    try:
        loop = ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ConfigError(f"'{host}' is not an IPv4 address", where="--listen",
                          key=url) from None
    if not loop and not args.allow_remote:
        raise ConfigError(f"'{host}' is not a loopback address; pass --allow-remote to "
                          "receive from the network", where="--listen", key=url)

    def say(text: str) -> None:
        print(text, flush=True)

    try:
        srv = receivers_for(url, list(rig_patch(cfg).lamps.values()), args.speed, say)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot listen: {getattr(exc, 'strerror', None) or exc}",
                          where="--listen", key=url) from None
    return srv, [f"{srv.scheme.upper()} {srv.url} universes {sorted(srv.universes)}"]


def start_listener(url: str, nodes: dict, args: argparse.Namespace, log: Any = None,
                   cfg: Config | None = None) -> tuple[Any, list[str]]:
    """A started simulator for one --listen URL and the lines that tell where it is."""
    scheme, _, rest = url.partition(":")
    if scheme == "modbus-tcp":
        return start_tcp(url, nodes, args.allow_remote, log)
    if scheme in ("sacn", "artnet") and cfg is not None:
        return start_net_dmx(url, cfg, args)
    try:
        if scheme == "modbus-rtu" and rest == "pty":
            from rig.sim.rtu import PtyRtuServer
            srv = PtyRtuServer(nodes, baud=args.baud, pace=not args.no_pace,
                               log=log).start()
            return srv, [f"PTY {srv.path}",
                         f"RTU modbus-rtu:{srv.path}?baud={args.baud} units {sorted(nodes)}"]
        if scheme == "dmx" and rest == "pty":
            from rig.sim.dmx import PtyDmxWidget
            srv = PtyDmxWidget().start()
            return srv, [f"DMX dmx:{srv.path}"]
    except OSError as exc:
        raise ConfigError(f"cannot open a pseudo-terminal: {exc.strerror or exc}",
                          where="--listen", key=url) from None
    raise ConfigError("must be modbus-tcp:HOST:PORT, modbus-rtu:pty or dmx:pty (or "
                      "sacn:HOST[:PORT], artnet:HOST[:PORT])",
                      where="--listen", key=url)


def _add_sensors(cfg: Any, nodes: dict, servers: list, args: argparse.Namespace) -> None:
    """The [[rig.sensors]] as simulated sensors on the same line as the lamp nodes, reading
    the truth (--truth, else the config itself) at the state the served devices report."""
    from rig.sensors import sensors_of
    from rig.sim.world import World, load_truth

    if not sensors_of(cfg):
        if args.truth:
            raise ConfigError("has no [[rig.sensors]]: nothing would read the truth",
                              file=cfg.path, key="--truth")
        return
    truth = load_truth(args.truth, cfg) if args.truth else cfg
    world = World(cfg, truth, args.seed).bind(
        lambda lp: nodes.get(lp.unit),
        lambda lp: next((s.universe for s in servers if hasattr(s, "universe")), None))
    # the first reading's imports and set geometry now, before the listeners are announced:
    # a sensor answers its first request as fast as its next
    world.true_lux([(n, *world.place(sn)) for n, sn in world.sensors.items()])
    for unit, node in world.sensor_nodes().items():
        if unit in nodes:
            raise ConfigError(f"unit {unit} is both a lamp node and a sensor; one simulated "
                              "line needs distinct unit ids", file=cfg.path, where="[rig]")
        nodes[unit] = node


def run(args: argparse.Namespace) -> int:
    servers: list[Any] = []
    log = None
    with held() as hits:  # Ctrl-C or SIGTERM: looked at only where it is safe
        try:
            from rig.sim.fault_spec import Injector

            token = control_token(args)
            cfg = load_config(args.config)
            nodes = firmware_nodes(build_nodes(cfg, args.speed), args, servers)
            _add_sensors(cfg, nodes, servers, args)
            injector = Injector(nodes, args.seed, transports(args.listen))
            apply_faults(args.fault, injector)
            log = open_log(args.log)
            lines: list[str] = []
            for url in args.listen:
                if hits:
                    break
                srv, told = start_listener(url, nodes, args, log, cfg)
                servers.append(srv)
                lines += told
            widgets = [s for s in servers if hasattr(s, "universe") and hasattr(s, "path")]
            if args.control and not hits:
                srv, told = start_control(args.control, injector, token, widgets)
                servers.append(srv)
                lines += told
            if hits:
                raise ConfigError("interrupted during start-up; nothing is served",
                                  where="rig sim")
            print("\n".join(lines), flush=True)  # only now: a client may connect
            from rig.sim.stdin import serve
            serve(injector, widgets)  # fault / reconnect / state commands on stdin
            while not hits:
                time.sleep(0.1)
        finally:
            for srv in reversed(servers):  # the listeners before a firmware line behind them
                srv.stop()
            if log is not None:
                log.close()
    print("simulated rig stopped", file=sys.stderr)
    return 0
