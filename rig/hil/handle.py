"""A running simulated rig, seen from outside: :class:`SimRig` and its :class:`TrafficLog`.

:func:`start_rig` runs `rig sim` as a subprocess — the Python lamp nodes, or with
``firmware=`` the firmware simulator behind the same faults — on a free loopback TCP port
and/or pseudo-terminals, with its control API on a free loopback port and its traffic log in
a directory of the caller's. The handle talks to it as any outside tool would: the control
API (``GET /units``, ``POST /units/{id}/faults``, ``POST /units/{id}/reconnect``), commands
on its stdin, the JSON-lines log. Nothing of the simulator runs in the test's process, so a
test's client meets the same sockets, threads and timing a user's console meets, and a
crashed simulator cannot take the test run with it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rig.childproc import LineReader, die_with_parent, stop_process

LISTEN = {"modbus-tcp": "modbus-tcp:127.0.0.1:0", "modbus-rtu": "modbus-rtu:pty",
          "dmx": "dmx:pty"}
START_TIMEOUT_S = 120.0  # [s] a loaded machine imports slowly; a healthy start is seconds


class SimError(RuntimeError):
    """The simulated rig did not start, or refused a request (its one-line message)."""


class TrafficLog:
    """The rig's traffic log (rig/sim/traffic.py): every request and reply, read afresh on
    each call, so it holds what happened up to now."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def records(self, unit: int | None = None, function: int | None = None,
                direction: str | None = None) -> list[dict[str, Any]]:
        """Every line as a dict, in order, optionally of one ``unit``, function code
        ``function`` (its exception replies included) and ``direction``."""
        if not self.path.exists():
            return []
        out = []
        for text in self.path.read_text(encoding="utf-8").splitlines():
            if not text.endswith("}"):  # a line being written right now
                continue
            rec = json.loads(text)
            if unit is not None and rec["unit"] != unit:
                continue
            if function is not None and rec["fc"] & 0x7F != function:
                continue
            if direction is None or rec["dir"] == direction:
                out.append(rec)
        return out

    def requests(self, unit: int | None = None, function: int | None = None
                 ) -> list[dict[str, Any]]:
        """The requests received (what your controller sent), oldest first."""
        return self.records(unit, function, "request")

    def replies(self, unit: int | None = None, function: int | None = None
                ) -> list[dict[str, Any]]:
        """The replies, sent or swallowed by a fault (``"sent": false``)."""
        return self.records(unit, function, "reply")

    def injected(self, unit: int | None = None, fault: str | None = None
                 ) -> list[dict[str, Any]]:
        """The lines a fault acted on (``fault``: only that one, e.g. "drop_replies")."""
        return [r for r in self.records(unit) if r["injected"] and
                (fault is None or fault in r["injected"])]


class SimRig:
    """A started `rig sim`: addresses, faults, state, log; :meth:`stop` ends it.

    ``host``/``port``: the Modbus TCP listener (None without one); ``pty``: the Modbus RTU
    line's pseudo-terminal; ``dmx_pty``: the DMX widget's; ``addresses``: every listener by
    kind; ``control_url``: the control API; ``log``: the :class:`TrafficLog`."""

    def __init__(self, proc: subprocess.Popen[str], out: LineReader, lines: dict[str, str],
                 log: Path, firmware: bool) -> None:
        self.proc, self._lines, self.firmware = proc, out, firmware
        self.control_url = lines["CONTROL"]
        self.host: str | None = None
        self.port: int | None = None
        self.addresses: dict[str, str] = {}
        if "TCP" in lines:
            self.host, _, port = lines["TCP"].removeprefix("modbus-tcp:").rpartition(":")
            self.port = int(port)
            self.addresses["modbus-tcp"] = f"{self.host}:{self.port}"
        self.pty: str | None = lines.get("PTY")
        if self.pty:
            self.addresses["modbus-rtu"] = self.pty
        self.dmx_pty: str | None = lines["DMX"].removeprefix("dmx:") if "DMX" in lines else None
        if self.dmx_pty:
            self.addresses["dmx"] = self.dmx_pty
        self.log = TrafficLog(log)

    # -- the control API ----------------------------------------------------------------
    def _call(self, method: str, path: str, body: dict[str, Any] | None = None
              ) -> dict[str, Any]:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.control_url + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return json.load(r)
        except urllib.error.HTTPError as exc:
            raise SimError(json.load(exc).get("error", str(exc))) from None

    @property
    def units(self) -> list[int]:
        """The Modbus unit ids served (lamp nodes and sensors)."""
        return sorted(int(u) for u in self._call("GET", "/units")["units"])

    def faults(self, unit: int, **fields: Any) -> dict[str, Any]:
        """Set fault fields on ``unit`` (docs/hil.md: ``drop_replies=2``,
        ``stall=["cone"]``, ...) and return all its faults now; with no fields, read them.
        A bad field raises :class:`SimError` with the one-line message, nothing changed."""
        if not fields:
            return self._call("GET", "/units")["units"][str(unit)]["faults"]
        return self._call("POST", f"/units/{unit}/faults", fields)["faults"]

    def state(self, unit: int | None = None) -> dict[str, Any]:
        """A unit's state (input registers by name, ``level`` the measured output level,
        ``watchdog_tripped``; Python nodes also ``targets``); without ``unit``, every unit's
        by id."""
        units = self._call("GET", "/units")["units"]
        if unit is None:
            return {int(u): v["state"] for u, v in units.items()}
        if str(unit) not in units:
            raise SimError(f"unit {unit} is not served (units {sorted(map(int, units))})")
        return units[str(unit)]["state"]

    def dmx(self) -> list[int]:
        """The 512 channel values the first simulated DMX widget last received."""
        widgets = self._call("GET", "/units").get("dmx", [])
        if not widgets:
            raise SimError("no DMX widget is served (listen='dmx')")
        return widgets[0]["channels"]

    def reconnect(self, unit: int) -> dict[str, Any]:
        """Bring back a node gone by ``disconnect_after``; its faults now."""
        return self._call("POST", f"/units/{unit}/reconnect")["faults"]

    def command(self, line: str) -> str:
        """One command on the simulator's stdin (``fault unit=1 drop_replies=2``,
        ``reconnect 1``, ``state 1``) and its reply line (``OK ...``, ``ERROR ...``)."""
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        reply = self._lines.next(30.0)
        if reply is None:
            raise SimError(f"rig sim did not answer '{line}' within 30 s")
        return reply

    # -- lifecycle ----------------------------------------------------------------------
    def stop(self) -> int:
        """End the simulator (SIGINT, as Ctrl-C; killed if it hangs); its exit status."""
        return stop_process(self.proc, signal.SIGINT, 30.0)

    def __enter__(self) -> SimRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def listen_urls(listen: str | Sequence[str]) -> list[str]:
    """`rig sim --listen` URLs for ``listen`` kinds ("modbus-tcp", "modbus-rtu", "dmx")."""
    kinds = [listen] if isinstance(listen, str) else list(listen)
    bad = [k for k in kinds if k not in LISTEN]
    if bad or not kinds:
        raise ValueError(f"listen must be one or more of {', '.join(LISTEN)}, not {bad or kinds}")
    return [LISTEN[k] for k in kinds]


def sim_command(config: str | os.PathLike[str], listen: str | Sequence[str], log: Path, *,
                faults: Iterable[str] = (), truth: str | os.PathLike[str] | None = None,
                seed: int = 0, speed: float = 1.0, pace: bool = False,
                firmware: str | os.PathLike[str] | None = None) -> list[str]:
    """The `rig sim` command line :func:`start_rig` runs."""
    args = [sys.executable, "-m", "rig.cli", "sim", os.fspath(config)]
    for url in listen_urls(listen):
        args += ["--listen", url]
    args += ["--control", "127.0.0.1:0", "--log", str(log), "--seed", str(seed),
             "--speed", repr(float(speed))]
    if not pace:
        args.append("--no-pace")
    if truth is not None:
        args += ["--truth", os.fspath(truth)]
    if firmware is not None:
        args += ["--firmware", os.fspath(firmware)]
    for spec in faults:
        args += ["--fault", spec]
    return args


def start_rig(config: str | os.PathLike[str], listen: str | Sequence[str], workdir: Path,
              **options: Any) -> SimRig:
    """Start `rig sim` for ``config`` (options: those of :func:`sim_command`) and wait
    until it serves; :class:`SimError` with its one-line message when it does not start."""
    log = Path(workdir) / "traffic.jsonl"
    args = sim_command(config, listen, log, **options)
    err_path = Path(workdir) / "rig-sim.stderr"
    with err_path.open("w") as err:
        proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=err, text=True, preexec_fn=die_with_parent)
    out, lines = LineReader(proc), {}
    try:
        while "CONTROL" not in lines:
            line = out.next(START_TIMEOUT_S)
            if line is None:
                raise SimError(f"rig sim said nothing for {START_TIMEOUT_S:.0f} s")
            if not line:
                proc.wait(30)
                said = err_path.read_text().strip().splitlines()
                raise SimError(said[-1] if said else f"rig sim exited ({proc.returncode})")
            word, _, rest = line.partition(" ")
            lines[word] = rest.split()[0] if rest else ""
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    return SimRig(proc, out, lines, log, firmware=options.get("firmware") is not None)
