"""The console's HTTP API and page (FastAPI), and the uvicorn server that runs it in a thread of its own.

Safe by default: it binds to loopback; any other address needs a token on every request and on the stream
(`X-Console-Token` or `Authorization: Bearer` headers, or `?token=`). Requests whose Host is not the console's own
are refused (a rebound DNS name), and so are state-changing ones from another page's Origin or without a JSON body
(a web page open in the operator's browser cannot drive the robot). Nothing is served from the file system but the
page's own three assets, read from the package by fixed names.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import secrets
import socket
import threading
from collections.abc import Awaitable, Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import uvicorn
from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from PIL import Image

from nicol.app.console.bridge import ConsoleBridge, Frame
from nicol.app.console.net import is_loopback
from nicol.behaviors.operator_nodes import OperatorError
from nicol.config.errors import ConfigError
from nicol.face.render import encode_png, render_face

ASSETS = {"index.html": "text/html", "console.js": "text/javascript", "console.css": "text/css"}
TOKEN_HEADER = "x-console-token"
STARTUP_TIMEOUT_S = 10.0
JPEG_QUALITY = 80


@lru_cache(maxsize=len(ASSETS))
def asset(name: str) -> bytes:
    """One of the page's own files, from the package (never a path a request names)."""
    return resources.files("nicol.app.console").joinpath("assets", name).read_bytes()


@dataclass(frozen=True)
class Access:
    """Who may talk to the console: the Host names it answers to and the token, when one is needed."""

    hosts: frozenset[str]
    token: str | None = None

    @classmethod
    def for_address(cls, host: str, port: int, token: str | None) -> Access:
        names = {host} | ({"127.0.0.1", "localhost", "::1"} if is_loopback(host) else set())
        return cls(frozenset(f"[{name}]:{port}" if ":" in name else f"{name}:{port}" for name in names), token)

    def refusal(self, headers: Any, query: Any, *, changes_state: bool) -> tuple[int, str] | None:
        """Why a request is refused (status and one line), or None."""
        host = headers.get("host", "")
        if host not in self.hosts:
            return 421, f"unexpected Host {host[:60]!r}: open the console at its own address"
        if self.token is not None:
            given = headers.get(TOKEN_HEADER) or query.get("token") or ""
            bearer = headers.get("authorization", "")
            if bearer.lower().startswith("bearer "):
                given = given or bearer[7:]
            if not secrets.compare_digest(given.encode(), self.token.encode()):
                return 401, "this console needs its token (?token=... or the X-Console-Token header)"
        origin = headers.get("origin")
        if changes_state and origin is not None and origin not in {f"http://{name}" for name in self.hosts}:
            return 403, f"refused: a request from another page ({origin[:60]})"
        return None


def create_app(bridge: ConsoleBridge, access: Access) -> FastAPI:
    """The console's ASGI app: the page's own three assets, the JSON API and the stream, behind the access guard."""
    app = FastAPI(title="nicol-app operator console", docs_url=None, redoc_url=None, openapi_url=None)
    _guard(app, access)
    _page_routes(app)
    _api_routes(app, bridge)
    _stream_route(app, bridge, access)
    return app


def _guard(app: FastAPI, access: Access) -> None:
    @app.middleware("http")
    async def guard(request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        changes_state = request.method not in ("GET", "HEAD")
        refused = access.refusal(request.headers, request.query_params, changes_state=changes_state)
        if refused is not None:
            return PlainTextResponse(refused[1] + "\n", status_code=refused[0])
        if changes_state and request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
            return PlainTextResponse("a request that changes the run is a JSON body (application/json)\n", 415)
        return await call_next(request)


def _page_routes(app: FastAPI) -> None:
    @app.get("/")
    async def page() -> HTMLResponse:
        return HTMLResponse(asset("index.html"), headers={"Cache-Control": "no-store"})

    @app.get("/console.js")
    async def script() -> Response:
        return Response(asset("console.js"), media_type=ASSETS["console.js"])

    @app.get("/console.css")
    async def style() -> Response:
        return Response(asset("console.css"), media_type=ASSETS["console.css"])


def _api_routes(app: FastAPI, bridge: ConsoleBridge) -> None:
    jpegs = _JpegCache()  # this console's own: frame numbers start afresh with each run's bridge

    @app.get("/api/state")
    async def state() -> JSONResponse:
        return JSONResponse(bridge.state())

    @app.post("/api/operator")
    async def operator(request: Request) -> JSONResponse:
        try:
            body = await request.json()
        except ValueError:
            return JSONResponse({"ok": False, "error": "the body is not JSON"}, status_code=400)
        try:
            parsed = bridge.submit(body)
        except OperatorError as error:
            return JSONResponse({"ok": False, "error": str(error)}, status_code=409)
        return JSONResponse({"ok": True, "queued": parsed.as_fields()})

    @app.get("/api/camera/{camera}.jpg")
    async def camera(camera: str) -> Response:
        if camera not in bridge.camera_names:  # a name from a fixed list, never a path
            return PlainTextResponse(f"no camera {camera[:40]!r}\n", status_code=404)
        frame = bridge.frame(camera)
        if frame is None:
            return Response(status_code=204)
        return Response(jpegs.encoded(camera, frame), media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    @app.get("/api/face.png")
    async def face() -> Response:
        frame = bridge.face()
        if frame is None:
            return Response(status_code=204)
        return Response(
            encode_png(render_face(frame, led_pitch_px=6)),
            media_type="image/png",
            headers={"Cache-Control": "no-store"},
        )


def _stream_route(app: FastAPI, bridge: ConsoleBridge, access: Access) -> None:
    @app.websocket("/api/stream")
    async def stream(websocket: WebSocket) -> None:
        refused = access.refusal(websocket.headers, websocket.query_params, changes_state=True)
        if refused is not None:
            await websocket.close(code=1008, reason=refused[1][:120])
            return
        await websocket.accept()
        messages = bridge.subscribe(asyncio.get_running_loop())
        try:
            await websocket.send_text(json.dumps({"type": "state", "state": bridge.state()}, default=str))
            recent = bridge.recent_records()
            if recent:
                await websocket.send_text(json.dumps({"type": "records", "records": recent}, default=str))
            while True:
                message = await messages.get()
                await websocket.send_text(json.dumps(message, default=str))
                if message["type"] == "end":
                    await websocket.close()
                    return
        except (WebSocketDisconnect, RuntimeError):
            return
        finally:
            bridge.unsubscribe(messages)


class _JpegCache:
    """Each camera's last picture as JPEG, encoded once however many pages ask for it."""

    def __init__(self) -> None:
        self._last: dict[str, tuple[int, bytes]] = {}

    def encoded(self, camera: str, frame: Frame) -> bytes:
        cached = self._last.get(camera)
        if cached is not None and cached[0] == frame.number:
            return cached[1]
        buffer = io.BytesIO()
        Image.fromarray(frame.picture).convert("RGB").save(buffer, format="JPEG", quality=JPEG_QUALITY)
        self._last[camera] = (frame.number, buffer.getvalue())
        return buffer.getvalue()


class ConsoleServer:
    """uvicorn in a background thread with its own event loop; `start` waits (bounded) until it listens."""

    def __init__(self, app: FastAPI, sock: socket.socket) -> None:
        self._sock = sock
        config = uvicorn.Config(
            app, log_level="warning", lifespan="off", ws="auto", timeout_graceful_shutdown=1, access_log=False
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._serve, name="nicol-console", daemon=True)
        self._failure: BaseException | None = None

    @property
    def port(self) -> int:
        return int(self._sock.getsockname()[1])

    def _serve(self) -> None:
        try:
            self._server.run(sockets=[self._sock])
        except BaseException as error:  # reported by start()
            self._failure = error

    def start(self, timeout_s: float = STARTUP_TIMEOUT_S) -> ConsoleServer:
        self._thread.start()
        waited = threading.Event()
        for _ in range(int(timeout_s / 0.01)):
            if self._server.started or not self._thread.is_alive():
                break
            waited.wait(0.01)
        if not self._server.started:
            self.stop()
            raise ConfigError(f"the console did not start: {self._failure or 'timed out'}", field="--console")
        return self

    def stop(self) -> None:
        self._server.should_exit = True
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        with contextlib.suppress(OSError):
            self._sock.close()


def urls(host: str, port: int, token: str | None) -> Iterable[str]:
    shown = f"[{host}]" if ":" in host else host
    yield f"http://{shown}:{port}/" + (f"?token={token}" if token else "")
