"""The console's HTTP and WebSocket API and its page (FastAPI; docs/console.md).

Every path but the page's own files (``/``, ``/static/...``: no rig data in them) needs the
token when the server has one: ``Authorization: Bearer TOKEN`` or ``?token=TOKEN``; without
it a request gets 401 and a WebSocket is refused with 401 before it opens. Bad values get
400 (an unknown lamp, cue or target 404) with ``{"detail": "<the CLI's one-line message>"}``
and nothing is sent. The OpenAPI document is ``/openapi.json``.
"""

from __future__ import annotations

import asyncio
import hmac
import json
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any
from urllib.parse import parse_qs

from fastapi import Body, FastAPI, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles

from rig.console.briefs import wishes_of
from rig.console.model import UnknownLamp
from rig.console.service import Console, UnknownCue
from rig.errors import ConfigError
from rig.section import Section

STATIC = Path(__file__).parent / "static"
OPEN_PATHS = ("/", "/favicon.ico")
NO_STORE = {"Cache-Control": "no-store"}
PUSH_S = 0.01  # [s] a push waits this long for more changes to go with it
CUE_KEYS = ("id", "name", "fade_s")  # of a cue recorded or planned
UNAUTHORIZED = "needs the console's token: Authorization: Bearer TOKEN, or ?token=TOKEN"


class Hub:
    """Wakes the WebSocket senders when the console changed (from any thread)."""

    def __init__(self) -> None:
        self.stamp = 0
        self.loop: asyncio.AbstractEventLoop | None = None
        self.event: asyncio.Event | None = None

    def bind(self) -> None:
        self.loop = asyncio.get_running_loop()
        self.event = asyncio.Event()

    def notify(self) -> None:
        """Thread-safe: a change happened."""
        if self.loop is not None and not self.loop.is_closed():
            try:
                self.loop.call_soon_threadsafe(self._bump)
            except RuntimeError:  # the loop closed meanwhile
                pass

    def _bump(self) -> None:
        self.stamp += 1
        self.event.set()
        self.event = asyncio.Event()

    async def newer(self, seen: int) -> int:
        while self.stamp <= seen:
            await self.event.wait()
        return self.stamp


class TokenGuard:
    """ASGI middleware: 401 for every request and WebSocket without the token."""

    def __init__(self, app: Any, token: str | None) -> None:
        self.app, self.token = app, token

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket") and self.token and \
                not _open(scope["path"]) and not self._ok(scope):
            await (_refuse_http(send) if scope["type"] == "http" else _refuse_ws(scope, send))
            return
        await self.app(scope, receive, send)

    def _ok(self, scope: dict) -> bool:
        got = ""
        for k, v in scope.get("headers", []):
            if k == b"authorization" and v.lower().startswith(b"bearer "):
                got = v[7:].decode("latin-1").strip()
        if not got:
            got = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token",
                                                                                 [""])[0]
        return hmac.compare_digest(got.encode(), self.token.encode())


def _open(path: str) -> bool:
    return path in OPEN_PATHS or path.startswith("/static/")


async def _refuse_http(send: Any) -> None:
    body = json.dumps({"detail": UNAUTHORIZED}).encode()
    await send({"type": "http.response.start", "status": 401,
                "headers": [(b"content-type", b"application/json"),
                            (b"www-authenticate", b"Bearer"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


async def _refuse_ws(scope: dict, send: Any) -> None:
    if "websocket.http.response" in scope.get("extensions", {}):
        body = json.dumps({"detail": UNAUTHORIZED}).encode()
        await send({"type": "websocket.http.response.start", "status": 401,
                    "headers": [(b"content-type", b"application/json")]})
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": 4401, "reason": "unauthorized"})


def create_app(console: Console, token: str | None = None) -> Any:
    """The ASGI app of ``console``, behind the token guard when ``token`` is given."""
    hub = Hub()

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        hub.bind()
        console.on_change = hub.notify
        yield
        console.on_change = None

    app = FastAPI(title="rig serve", version="1",
                  description="The live console of a lamp rig (docs/console.md).",
                  docs_url=None, redoc_url=None, lifespan=lifespan)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    _errors(app)
    _page_routes(app)
    _live_routes(app, console)
    _cue_routes(app, console)
    _view_routes(app, console)
    _socket(app, console, hub)
    return TokenGuard(app, token)


def _errors(app: FastAPI) -> None:
    @app.exception_handler(ConfigError)
    async def config_error(_req: Request, exc: ConfigError) -> JSONResponse:
        status = 404 if isinstance(exc, UnknownLamp | UnknownCue) or \
            "no target of this name" in str(exc) else 400
        return JSONResponse({"detail": str(exc)}, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def bad_body(req: Request, exc: RequestValidationError) -> JSONResponse:
        errs = exc.errors()
        what = errs[0].get("msg", "invalid") if errs else "invalid"
        where = ".".join(str(x) for x in errs[0].get("loc", ())) if errs else "body"
        kind = errs[0].get("type") if errs else None
        if kind == "json_invalid":
            where, what = "body", f"not valid JSON ({errs[0].get('ctx', {}).get('error', '')})"
        elif kind == "dict_type" and where == "body":
            what = "must be a JSON object, sent as Content-Type: application/json"
        return JSONResponse({"detail": f"{req.method} {req.url.path}: {where}: {what}"},
                            status_code=400)


def _page_routes(app: FastAPI) -> None:
    @app.get("/", include_in_schema=False)
    def page() -> FileResponse:
        return FileResponse(STATIC / "index.html", headers=NO_STORE)

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon() -> Response:
        return Response(status_code=204)


def _live_routes(app: FastAPI, c: Console) -> None:
    @app.get("/api/state", tags=["live"], summary="The whole console state")
    def state() -> dict[str, Any]:
        return c.state()

    @app.post("/api/lamps/{name}", tags=["live"],
              summary="Change a lamp: level, cone_deg, doors_deg, flaps (settings-file keys)")
    def lamp(name: str, body: Annotated[dict[str, Any], Body(examples=[{"level": 0.5}])]
             ) -> dict[str, Any]:
        c.set_lamp(name, body)
        return c.state()["lamps"][name]

    @app.post("/api/lamps/{name}/park", tags=["live"], summary="Hold a lamp at a level")
    def park(name: str, body: Annotated[dict[str, Any], Body(examples=[{"level": 0.3}])]
             ) -> dict[str, Any]:
        c.park(name, _only(body, ("level",), f"POST /api/lamps/{name}/park").get("level"))
        return c.state()["lamps"][name]

    @app.delete("/api/lamps/{name}/park", tags=["live"], summary="Release a parked lamp")
    def unpark(name: str) -> dict[str, Any]:
        c.park(name, None)
        return c.state()["lamps"][name]

    @app.post("/api/blackout", tags=["live"],
              summary="Blackout: toggles, or {\"on\": true|false}")
    def blackout(body: Annotated[dict[str, Any] | None, Body()] = None) -> dict[str, Any]:
        c.set_blackout(_only(body, ("on",), "POST /api/blackout").get("on"))
        return {"blackout": c.blackout}

    @app.post("/api/grand_master", tags=["live"], summary="Grand master 0..1")
    def grand_master(body: Annotated[dict[str, Any], Body(examples=[{"value": 0.8}])]
                     ) -> dict[str, Any]:
        c.set_grand_master(_only(body, ("value",), "POST /api/grand_master").get("value"))
        return {"grand_master": c.grand_master}

    @app.get("/api/log", tags=["live"], summary="Log entries after seq `since`")
    def log(since: int = 0) -> dict[str, Any]:
        return {"seq": c.log.seq, "entries": c.log.since(since)}

    @app.get("/api/stats", tags=["live"], summary="Applies per bus, previews rendered")
    def stats() -> dict[str, Any]:
        return c.stats()


def _cue_routes(app: FastAPI, c: Console) -> None:
    @app.get("/api/cues", tags=["cues"], summary="Every cue with its lamps")
    def cues() -> dict[str, Any]:
        return {"cues": [cue.as_dict() for cue in c.cues.ordered()], "cue": c.cue}

    @app.post("/api/cues", tags=["cues"], summary="Record the faders as a cue")
    def record(body: Annotated[dict[str, Any] | None, Body(examples=[{"name": "open",
                                                                    "fade_s": 2.0}])] = None
               ) -> dict[str, Any]:
        return c.record(_only(body, CUE_KEYS, "POST /api/cues")).as_dict()

    @app.patch("/api/cues/{cue_id}", tags=["cues"], summary="Rename a cue, change its fade")
    def edit(cue_id: str, body: Annotated[dict[str, Any], Body()]) -> dict[str, Any]:
        return c.edit_cue(cue_id, _only(body, ("name", "fade_s"), f"PATCH /api/cues/{cue_id}")
                          ).as_dict()

    @app.delete("/api/cues/{cue_id}", tags=["cues"], summary="Delete a cue")
    def delete(cue_id: str) -> dict[str, Any]:
        c.delete_cue(cue_id)
        return {"deleted": cue_id}

    @app.post("/api/cues/{cue_id}/go", tags=["cues"], summary="GO: run a cue with its fade")
    def go(cue_id: str) -> dict[str, Any]:
        return c.go(cue_id).as_dict()

    @app.post("/api/go", tags=["cues"], summary="GO the next cue")
    def go_next() -> dict[str, Any]:
        return c.go(None, +1).as_dict()

    @app.post("/api/back", tags=["cues"], summary="BACK: the previous cue, with its fade")
    def back() -> dict[str, Any]:
        return c.go(None, -1).as_dict()

    @app.post("/api/blind", tags=["cues"],
              summary="Edit a cue blind ({\"cue\": id}), or back to live ({\"cue\": null})")
    def blind(body: Annotated[dict[str, Any], Body(examples=[{"cue": "1"}])]) -> dict[str, Any]:
        c.set_blind(_only(body, ("cue",), "POST /api/blind").get("cue"))
        return {"blind": c.blind}

    @app.post("/api/cues/{cue_id}/lamps/{name}", tags=["cues"],
              summary="Change a lamp in a cue (blind): nothing is sent")
    def cue_lamp(cue_id: str, name: str, body: Annotated[dict[str, Any], Body()]
                 ) -> dict[str, Any]:
        return c.set_cue_lamp(cue_id, name, body).as_dict()

    @app.get("/api/brief", tags=["cues"], summary="The lux wish of each target")
    def brief() -> dict[str, Any]:
        return {"wishes": wishes_of(c.cfg)}

    @app.post("/api/plan", tags=["cues"],
              summary="A new cue from the planner (the brief, or edited wishes)")
    def plan(body: Annotated[dict[str, Any] | None,
                             Body(examples=[{"wishes": {"face": 700}}])] = None
             ) -> dict[str, Any]:
        cue, planned = c.plan(_only(body, ("wishes", *CUE_KEYS), "POST /api/plan"))
        return {"cue": cue.as_dict(), "plan": {"success": planned.success,
                                               "message": planned.message}}


def _view_routes(app: FastAPI, c: Console) -> None:
    @app.post("/api/view", tags=["picture"], summary="Choose the camera and the grid")
    def view(body: Annotated[dict[str, Any], Body(examples=[{"camera": "main",
                                                                   "grid": "stage"}])]
             ) -> dict[str, Any]:
        body = _only(body, ("camera", "grid"), "POST /api/view")
        c.set_view(body.get("camera", c.camera), body.get("grid", c.grid))
        return {"camera": c.camera, "grid": c.grid}

    @app.get("/api/preview.png", tags=["picture"], summary="The newest preview (PNG)")
    def preview() -> Response:
        return _png(c.view.preview, "no preview (yet): the config needs set geometry and a "
                    "camera")

    @app.get("/api/map.png", tags=["picture"], summary="The newest false-colour map (PNG)")
    def lux_map() -> Response:
        return _png(c.view.map_png, "no map (yet): the config needs a [[grids]] surface")


def _only(body: dict[str, Any] | None, keys: tuple[str, ...], where: str) -> dict[str, Any]:
    """``body`` (None: {}) when it names only ``keys``; else ConfigError naming the request
    and the first other key (a typo'd key was silently ignored: the change not made)."""
    Section(body or {}, where, "").finish(extra_allowed=keys)
    return body or {}


def _png(data: bytes | None, missing: str) -> Response:
    if data is None:
        return JSONResponse({"detail": missing}, status_code=404)
    return Response(data, media_type="image/png", headers=NO_STORE)


def _socket(app: FastAPI, c: Console, hub: Hub) -> None:
    @app.websocket("/ws")
    async def ws(socket: WebSocket) -> None:
        await socket.accept()
        seen = hub.stamp
        recv = asyncio.ensure_future(socket.receive())
        change: asyncio.Future | None = None
        try:
            await socket.send_text(json.dumps(c.state()))
            while True:
                if change is None:
                    change = asyncio.ensure_future(hub.newer(seen))
                done, _ = await asyncio.wait({recv, change},
                                             return_when=asyncio.FIRST_COMPLETED)
                if recv in done:
                    if recv.result()["type"] == "websocket.disconnect":
                        return
                    recv = asyncio.ensure_future(socket.receive())
                if change in done:
                    await asyncio.sleep(PUSH_S)  # what changes meanwhile goes in this push
                    seen, change = hub.stamp, None
                    await socket.send_text(json.dumps(c.state()))
        except Exception:  # noqa: BLE001 - a page that went away changes nothing
            return
        finally:
            for t in (recv, change):
                if t is not None:
                    t.cancel()
