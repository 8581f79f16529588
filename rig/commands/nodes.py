"""List the Art-Net nodes on the network: `rig nodes artnet:HOST[:PORT][?timeout=S]` (ArtPoll).

Sends one ArtPoll to HOST (a node's address or a broadcast address such as 192.168.1.255 or
255.255.255.255) and prints one line per node whose ArtPollReply arrives within S seconds
(default 1): its IP and UDP port, short and long name, and the Port-Addresses of its output
ports (Net/Sub-Net/Universe). Replies are awaited on UDP 6454, where the Art-Net spec has
nodes answer; with a PORT other than 6454 (a simulated node, `rig sim --listen
artnet:127.0.0.1:0`) on a free port, which the node answers as well. Exit status 1 when no
node answered, 2 for a bad URL.
"""

from __future__ import annotations

import argparse
import math
import socket
import sys
from urllib.parse import parse_qsl

from rig.commands.common import print_json
from rig.devices import parse_url
from rig.devices.artnet import PORT, Node, discover
from rig.errors import BusError, ConfigError

DEFAULT_TIMEOUT_S = 1.0
MAX_TIMEOUT_S = 60.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("url", metavar="URL", help="artnet:HOST[:PORT][?timeout=S], HOST a node's "
                   "address or a broadcast address; timeout [s] default 1")
    p.add_argument("--json", action="store_true", help="a JSON list, one object per node")


def parse_nodes_url(text: str) -> tuple[str, int, float]:
    """(host IP, port, timeout [s]) of an ``artnet:HOST[:PORT][?timeout=S]`` URL; a bad one
    raises ConfigError naming the URL and the reason."""
    base, _, query = text.partition("?")
    try:
        if not base.startswith("artnet:"):
            raise ValueError("must be artnet:HOST[:PORT][?timeout=S], e.g. "
                             "'artnet:192.168.1.255?timeout=2'")
        target = parse_url(base).target
        timeout = DEFAULT_TIMEOUT_S
        for k, v in parse_qsl(query, keep_blank_values=True):
            if k != "timeout":
                raise ValueError(f"unknown option '{k}' (known: timeout)")
            try:
                timeout = float(v)
            except ValueError:
                raise ValueError(f"option 'timeout' must be a number, got '{v}'") from None
            if not (math.isfinite(timeout) and 0 < timeout <= MAX_TIMEOUT_S):
                raise ValueError(f"option 'timeout' must be in (0, {MAX_TIMEOUT_S:g}] s, "
                                 f"got '{v}'")
        host, sep, port = target.rpartition(":")
        if not sep:
            host, port = target, str(PORT)
        try:
            ip = socket.gethostbyname(host)
        except OSError:
            raise ValueError(f"unknown host '{host}'") from None
    except ValueError as exc:
        raise ConfigError(str(exc), where=f"URL '{text}'") from None
    return ip, int(port), timeout


def run(args: argparse.Namespace) -> int:
    ip, port, timeout = parse_nodes_url(args.url)
    try:
        nodes = discover(ip, port, timeout_s=timeout, reply_port=PORT if port == PORT else 0)
    except OSError as exc:
        raise BusError(f"ArtPoll to {ip}:{port}: {exc.strerror or exc}") from None
    if args.json:
        print_json([_as_dict(n) for n in nodes])
    else:
        for n in nodes:
            print(_line(n))
    if not nodes:
        print(f"rig: no Art-Net nodes answered within {timeout:g} s", file=sys.stderr)
        return 1
    return 0


def _as_dict(n: Node) -> dict:
    return {"ip": n.ip, "port": n.port, "short_name": n.short_name, "long_name": n.long_name,
            "port_addresses": list(n.port_addresses)}


def _line(n: Node) -> str:
    ports = ", ".join(f"{a} (net {a >> 8} sub-net {a >> 4 & 0x0F} universe {a & 0x0F})"
                      for a in n.port_addresses) or "none"
    return f"{n.ip}:{n.port}  {n.short_name!r}  {n.long_name!r}  Port-Addresses {ports}"
