"""The simulated rig's control API: a small JSON server on loopback (`rig sim --control`).

- ``GET /units``: every served unit with its kind, state (the input registers by name, the
  motor targets and the watchdog for a lamp node) and its faults now.
- ``POST /units/{id}/faults``: set faults from a JSON object of fault fields, checked and
  applied by :mod:`rig.sim.fault_spec` as `--fault` does; the unit's faults are returned.
- ``POST /units/{id}/reconnect``: a node gone by ``disconnect_after`` answers again.

Bad requests get a 4xx and ``{"error": "<one line>"}``: 400 for a bad body or fault (the
message `--fault` would print), 404 for an unknown unit or path. With a ``token`` every
request must carry ``Authorization: Bearer TOKEN`` or ``?token=TOKEN`` (else 401), as
`rig serve` asks; `rig sim`
needs one to bind anything but loopback. ``GET /units`` also lists the simulated DMX
widgets under ``"dmx"`` (their path, packets received and the 512 channel values).
"""

from __future__ import annotations

import hmac
import json
import socket
import threading
from collections.abc import Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit

from rig.sim.fault_spec import FIELDS, FaultSpecError, Injector
from rig.sim.faults import Faults


def faults_json(faults: Faults) -> dict[str, Any]:
    """The fault fields of ``faults`` as JSON values (``stall`` sorted), and ``disconnected``."""
    out = {name: getattr(faults, name) for name in FIELDS}
    out["stall"] = sorted(faults.stall)
    out["disconnected"] = faults.disconnected
    return out


def unit_json(node: Any) -> dict[str, Any]:
    """One unit for ``GET /units``: kind, state and faults."""
    if hasattr(node, "report"):  # a firmware node: what its simulator reports
        state, kind = node.report(), "lamp"
    elif hasattr(node, "motors"):  # a lamp node
        with node.lock:
            state: dict[str, Any] = dict(node.state())
            state["targets"] = dict(node.target)
            state["watchdog_tripped"] = node.watchdog_tripped
        kind = "lamp"
    else:
        state, kind = {"reads": node.reads, "max_lux": node.max_lux}, "sensor"
    if kind == "lamp":
        state["level"] = state["level_out"]  # the measured output level, by its short name
    return {"kind": kind, "state": state, "faults": faults_json(node.faults)}


def units_json(nodes: dict[int, Any], units: Sequence[int] | None = None,
               widgets: Sequence[Any] = ()) -> dict[str, Any]:
    """``GET /units``: ``units`` (default all) by id, and the DMX ``widgets``."""
    out: dict[str, Any] = {"units": {str(u): unit_json(nodes[u])
                                     for u in (sorted(nodes) if units is None else units)}}
    if widgets:
        out["dmx"] = [{"path": w.path, "packets": w.packets, "channels": list(w.universe)}
                      for w in widgets]
    return out


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:  # quiet: the traffic log talks
        pass

    def _send(self, status: int, body: dict[str, Any]) -> None:
        data = json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    @property
    def route(self) -> str:
        """The request's path without its query."""
        return urlsplit(self.path).path

    def _authorized(self) -> bool:
        """True when no token is needed or the request carries it; else a 401 is sent."""
        token = self.server.owner.token
        if token is None:
            return True
        scheme, _, given = (self.headers.get("Authorization") or "").partition(" ")
        if scheme.lower() != "bearer":
            given = parse_qs(urlsplit(self.path).query).get("token", [""])[0]
        if given and hmac.compare_digest(given.strip().encode(), token.encode()):
            return True
        self.send_response(401)
        self.send_header("WWW-Authenticate", 'Bearer realm="rig sim"')
        data = json.dumps({"error": "needs the control token (Authorization: Bearer "
                                    "TOKEN, or ?token=TOKEN, as given to rig sim --token)"}
                          ).encode()
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)
        return False

    def do_GET(self) -> None:
        if not self._authorized():
            return None
        if self.route.rstrip("/") != "/units":
            return self._send(404, {"error": f"no such path '{self.path}' (GET /units)"})
        owner = self.server.owner
        try:
            body = units_json(owner.injector.nodes, widgets=owner.widgets)
        except RuntimeError as exc:  # a firmware node's simulator stopped answering
            return self._send(503, {"error": str(exc)})
        self._send(200, body)

    def do_POST(self) -> None:
        if not self._authorized():
            return None
        parts = self.route.strip("/").split("/")
        if len(parts) != 3 or parts[0] != "units" or parts[2] not in ("faults", "reconnect"):
            return self._send(404, {"error": f"no such path '{self.path}' (POST "
                                             "/units/ID/faults or /units/ID/reconnect)"})
        injector = self.server.owner.injector
        if not parts[1].isdigit() or int(parts[1]) not in injector.nodes:
            return self._send(404, {"error": f"unit {parts[1]} is not served (units "
                                             f"{sorted(injector.nodes)})"})
        unit = int(parts[1])
        try:
            body = self._body()
            if parts[2] == "faults":
                faults = injector.apply(unit, body)
            else:
                faults = injector.reconnect(unit)
        except FaultSpecError as exc:
            return self._send(400, {"error": str(exc)})
        self._send(200, {"unit": unit, "faults": faults_json(faults)})

    def _body(self) -> dict[str, Any]:
        length = int(self.headers.get("Content-Length") or 0)
        raw = self.rfile.read(length) if length else b"{}"
        try:
            body = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as exc:
            raise FaultSpecError(f"the body is not JSON: {exc}") from None
        if not isinstance(body, dict):
            raise FaultSpecError("the body must be a JSON object of fault fields")
        return body


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    owner: ControlServer


class _Server6(_Server):
    address_family = socket.AF_INET6


class ControlServer:
    """Serve the control API for the nodes of ``injector`` on host:port (0: a free port);
    ``token``: every request must carry it (``Authorization: Bearer TOKEN``); ``widgets``:
    the simulated DMX widgets to report."""

    def __init__(self, injector: Injector, host: str = "127.0.0.1", port: int = 0,
                 token: str | None = None, widgets: Sequence[Any] = ()) -> None:
        self.injector, self.host, self.port, self.token = injector, host, port, token
        self.widgets = list(widgets)
        self._server: _Server | None = None

    def start(self) -> ControlServer:
        """Bind (OSError when the address is unusable) and serve from a thread."""
        cls = _Server6 if ":" in self.host else _Server
        self._server = cls((self.host, self.port), _Handler)
        self._server.owner = self
        self.port = self._server.server_address[1]
        threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05},
                         name=f"sim-control {self.port}", daemon=True).start()
        return self

    def stop(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"
