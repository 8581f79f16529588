"""`rig sim`'s commands on stdin, one per line, one reply line on stdout (as lampnode-sim).

    fault unit=1 drop_replies=2     -> OK {"unit": 1, "faults": {...}}   (rig/sim/fault_spec.py)
    reconnect 1                     -> OK {"unit": 1, "faults": {...}}
    state [UNIT]                    -> STATE {"units": {...}}   (as GET /units of the control API)

Anything else, or a bad fault, is ``ERROR <one line>``; nothing is changed then.
"""

from __future__ import annotations

import json
import os
import sys
import threading
from collections.abc import Sequence
from typing import IO, Any

from rig.sim.control import faults_json, units_json
from rig.sim.fault_spec import FaultSpecError, Injector, check_unit, parse_fault


def command(line: str, injector: Injector, widgets: Sequence[Any] = ()) -> str:
    """The reply line to one command ``line`` (see the module's list)."""
    word, _, rest = line.strip().partition(" ")
    nodes = injector.nodes
    try:
        if word == "fault":
            spec = parse_fault(rest)
            unit, faults = spec.unit, injector.apply(spec.unit, spec.fields)
        elif word in ("reconnect", "state") and (rest.strip().isdigit() or
                                                 word == "state" and not rest.strip()):
            units = [int(rest)] if rest.strip() else sorted(nodes)
            for unit in units:
                check_unit(unit, nodes)
            if word == "state":
                return "STATE " + json.dumps(units_json(nodes, units, widgets))
            unit, faults = units[0], injector.reconnect(units[0])
        else:
            return ("ERROR unknown command (fault unit=N field=value ..., reconnect UNIT, "
                    "state [UNIT])")
    except (FaultSpecError, RuntimeError) as exc:  # RuntimeError: a firmware node gone
        return f"ERROR {exc}"
    return "OK " + json.dumps({"unit": unit, "faults": faults_json(faults)})


def serve(injector: Injector, widgets: Sequence[Any] = (), fd: int = 0,
          stdout: IO[str] | None = None) -> threading.Thread | None:
    """Answer commands from file descriptor ``fd`` (stdin) in a daemon thread until end of
    file. Not started when it is a terminal this process does not own (run in the
    background: reading would stop it). Read with os.read, never through sys.stdin: a
    daemon thread blocked inside a buffered reader would hold its lock at exit."""
    out = stdout or sys.stdout
    try:
        if os.isatty(fd) and os.tcgetpgrp(fd) != os.getpgrp():
            return None
    except OSError:
        return None

    def loop() -> None:
        pending = b""
        try:
            while chunk := os.read(fd, 4096):
                *lines, pending = (pending + chunk).split(b"\n")
                for line in lines:
                    if line.strip():
                        text = line.decode("utf-8", "replace")
                        print(command(text, injector, widgets), file=out, flush=True)
        except (OSError, ValueError):  # stdin or stdout closed under us: no more commands
            pass

    thread = threading.Thread(target=loop, name="sim-stdin", daemon=True)
    thread.start()
    return thread
