"""Serve the live console: a browser page that drives the rig and shows what every change
does to the light (docs/console.md).

Loopback only unless --listen names another address; then a token is needed (--token,
--token-file PATH or $LAMPRIG_SERVE_TOKEN, which keep it out of `ps`; or
one is generated and printed). Ctrl-C or SIGTERM stop it: the apply in flight ends, the
rig keeps its last committed state, and the command says so.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import secrets
import socket
from typing import Any

from rig.backends import BACKEND_HELP, check_backends
from rig.calibration import add_calibration_argument
from rig.commands.common import load
from rig.errors import ConfigError
from rig.interrupts import Interrupted, held, interrupt_on_term
from rig.outfile import check_data_name
from rig.tokenfile import read_token_file

TOKEN_ENV = "LAMPRIG_SERVE_TOKEN"

DEFAULT_LISTEN = "127.0.0.1:8080"
DEFAULT_BACKEND = "sim"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="rig config (TOML); with a [rig] patch the rig is driven, "
                   "without one the console shows the twin only")
    p.add_argument("--listen", default=DEFAULT_LISTEN, metavar="HOST:PORT",
                   help=f"address of the console (default {DEFAULT_LISTEN}; port 0: any free "
                        "port; other than loopback needs a token)")
    p.add_argument("--backend", action="append", metavar="URL",
                   help=f"{BACKEND_HELP}; default {DEFAULT_BACKEND}")
    p.add_argument("--truth", metavar="TOML", help="on the simulated rig: the physical truth "
                   "its sensors read (rig/sim/world.py)")
    p.add_argument("--token", help="the token every request must carry (default: none on "
                   "loopback, a generated one on any other address)")
    p.add_argument("--token-file", metavar="PATH", help="read the token from the first line "
                   "of PATH (kept out of the command line that `ps` shows); or set "
                   f"${TOKEN_ENV}")
    p.add_argument("--cues", metavar="FILE", help="the cue file (default: CONFIG's name "
                   "with .cues.json, next to it)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated sensors' noise")
    add_calibration_argument(p)


def parse_listen(text: str) -> tuple[str, int]:
    """HOST:PORT (IPv6 in brackets) → (host, port); ConfigError naming --listen."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"must be HOST:PORT with a port 0..65535, got '{text}'",
                          key="--listen")
    return host, int(port)


def is_loopback(host: str) -> bool:
    """True if every address ``host`` resolves to is a loopback address."""
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError):
        raise ConfigError(f"host '{host}' does not resolve", key="--listen") from None
    return all(ipaddress.ip_address(i[4][0].split("%")[0]).is_loopback for i in infos)


def given_token(args: argparse.Namespace) -> str | None:
    """The token the user gave: ``--token``, else the first line of ``--token-file``, else
    ``$LAMPRIG_SERVE_TOKEN``, else None; both flags at once is a one-line error."""
    token_file = getattr(args, "token_file", None)
    if args.token is not None and token_file is not None:
        raise ConfigError("give one of --token and --token-file, not both", where="--token")
    if token_file is not None:
        return read_token_file(token_file)
    if args.token is not None:
        return args.token
    env = os.environ.get(TOKEN_ENV)
    if env is not None and not env.strip():
        raise ConfigError("must not be empty", where=f"environment {TOKEN_ENV}")
    return None if env is None else env.strip()


def token_for(host: str, token: str | None) -> tuple[str | None, bool]:
    """The token to require and whether it was generated: ``token``, else a generated one
    when ``host`` is not loopback, else none."""
    if token is not None and not token.strip():
        raise ConfigError("must not be empty", key="--token")
    if token is None and not is_loopback(host):
        return secrets.token_urlsafe(18), True
    return token, False


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on (host, port); ConfigError naming --listen when it cannot be."""
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
        sock = socket.socket(info[0], socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(info[4])
        sock.listen(128)
    except OSError as exc:
        raise ConfigError(f"cannot listen on {host}:{port}: {exc.strerror or exc}",
                          key="--listen") from None
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket, token: str | None) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/" + (f"?token={token}" if token else "")


def backends_of(args: argparse.Namespace) -> tuple[str, ...]:
    backends = tuple(args.backend or [DEFAULT_BACKEND])
    return () if "config" in backends else backends


def prepare(args: argparse.Namespace) -> tuple[Any, str | None, socket.socket, bool]:
    """Everything before serving: the console (started), the token, the bound socket and
    whether the token was generated."""
    from rig.console.cues import default_cue_file
    from rig.console.service import Console
    from rig.measure import simulated_truth

    check_data_name(args.cues, "--cues", "JSON")
    host, port = parse_listen(args.listen)
    token, generated = token_for(host, given_token(args))
    cfg = load(args.config, args.calibration)
    backends = backends_of(args)
    check_backends(backends, cfg.patch)
    if cfg.patch is not None:
        simulated_truth(cfg, args.truth, backends, args.seed)
    elif args.truth is not None:
        raise ConfigError("needs a config with a [rig] patch", key="--truth")
    console = Console(cfg, args.cues or str(default_cue_file(args.config)), backends)
    sock = bind(host, port)
    console.start()
    return console, token, sock, generated


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from rig.console.app import create_app

    with held() as hits:
        console, token, sock, generated = prepare(args)
    if hits:
        console.close()
        raise ConfigError("interrupted during start-up; nothing was sent", where="rig serve")
    app = create_app(console, token)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False,
                                           timeout_graceful_shutdown=2, ws="websockets-sansio"))
    where = "loopback only" if token is None else "token required"
    print(f"rig serve: console at {url_of(sock, token)} ({where})", flush=True)
    if generated:
        print(f"rig serve: generated token {token}", flush=True)
    why = "stopped"
    try:
        with interrupt_on_term():
            server.run(sockets=[sock])
    except Interrupted as exc:
        why = "stopped (Ctrl-C)" if exc.signum == 2 else "stopped (SIGTERM)"
    finally:
        sock.close()
    print(f"rig serve: {why}; " + goodbye(console), flush=True)
    return 0


def goodbye(console: Any) -> str:
    """Stop the console and say what the rig holds."""
    from rig.apply import describe_twin

    last, dropped = console.close()
    if console.patch is None:
        return "twin only: nothing was sent to any rig"
    if not last:
        return "nothing was sent: the rig is as it was"
    held_ = "; ".join(f"{n} {describe_twin(v)}" for n, v in sorted(last.items()))
    note = f" ({dropped} change(s) waiting to be sent were dropped)" if dropped else ""
    return f"the rig keeps its last committed state: {held_}{note}"


