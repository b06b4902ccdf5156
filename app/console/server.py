"""The console's HTTP API and page (FastAPI), and the uvicorn server that runs it in a thread of its own.

Safe by default: it binds to loopback; any other address needs a token on every request and on the stream
(`X-Console-Token` or `Authorization: Bearer` headers, or `?token=`). Requests whose Host is not the console's own
are refused (a rebound DNS name), and so are state-changing ones from another page's Origin or without a JSON body
(a web page open in the operator's browser cannot drive the robot). Nothing is served from the file system but the
page's own three assets, read from the package by fixed names.

An operator request's body is bounded (MAX_BODY_BYTES, refused as it arrives, before it is read whole), its
nesting too, and its numbers are finite. The answer comes once the run has applied the action at its next safe
point (or refused it), within a bounded wait. Every refusal of a request that passed the access checks is one line
to the client and one `operator` record of the study log, written by the run's thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import math
import secrets
import socket
import threading
from collections.abc import Awaitable, Callable, Iterable
from concurrent.futures import Future
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import uvicorn
from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from PIL import Image

from nicol.app.console.bridge import ConsoleBridge, Frame, RunBusyError, action_of
from nicol.app.console.net import (
    LOOPBACK_NAMES,
    is_every_address,
    is_loopback,
    is_own_address,
    machine_names,
    split_host,
)
from nicol.behaviors.operator_nodes import OperatorError
from nicol.config.errors import ConfigError
from nicol.face.render import encode_png, render_face

ASSETS = {"index.html": "text/html", "console.js": "text/javascript", "console.css": "text/css"}
TOKEN_HEADER = "x-console-token"
STARTUP_TIMEOUT_S = 10.0
JPEG_QUALITY = 80
MAX_BODY_BYTES = 64 * 1024  # an operator request is a few hundred bytes; a say text at most 500 characters
MAX_NESTING = 16  # brackets deep (a request is two)
MAX_NUMBER_DIGITS = 30  # an integer longer than this is not a coordinate


@lru_cache(maxsize=len(ASSETS))
def asset(name: str) -> bytes:
    """One of the page's own files, from the package (never a path a request names)."""
    return resources.files("nicol.app.console").joinpath("assets", name).read_bytes()


@dataclass(frozen=True)
class Access:
    """Who may talk to the console: the Host names it answers to and the token, when one is needed."""

    hosts: frozenset[str]
    token: str | None = None
    every_address_port: int | None = None  # bound to every address: any Host naming this machine on this port
    machine_names: frozenset[str] = frozenset()

    @classmethod
    def for_address(cls, host: str, port: int, token: str | None) -> Access:
        names = {host} | (set(LOOPBACK_NAMES) if is_loopback(host) else set())
        hosts = frozenset(f"[{name}]:{port}" if ":" in name else f"{name}:{port}" for name in names)
        if is_every_address(host):
            return cls(hosts, token, every_address_port=port, machine_names=machine_names())
        return cls(hosts, token)

    def accepts_host(self, value: str) -> bool:
        """Whether a Host header (`name:port`) names the console: its own address or, bound to every address, one
        of this machine's names or addresses with its port. A foreign name (DNS rebinding) never does."""
        if value in self.hosts:
            return True
        if self.every_address_port is None:
            return False
        named = split_host(value)
        if named is None or named[1] != self.every_address_port:
            return False
        return named[0] in self.machine_names or is_own_address(named[0])

    def refusal(self, headers: Any, query: Any, *, changes_state: bool) -> tuple[int, str] | None:
        """Why a request is refused (status and one line), or None."""
        host = headers.get("host", "")
        if not self.accepts_host(host):
            return 421, f"unexpected Host {host[:60]!r}: open the console at its own address"
        if self.token is not None:
            given = headers.get(TOKEN_HEADER) or query.get("token") or ""
            bearer = headers.get("authorization", "")
            if bearer.lower().startswith("bearer "):
                given = given or bearer[7:]
            if not secrets.compare_digest(given.encode(), self.token.encode()):
                return 401, "this console needs its token (?token=... or the X-Console-Token header)"
        origin = headers.get("origin")
        if (
            changes_state
            and origin is not None
            and not (origin.startswith("http://") and self.accepts_host(origin[7:]))
        ):
            return 403, f"refused: a request from another page ({origin[:60]})"
        return None


def create_app(bridge: ConsoleBridge, access: Access) -> FastAPI:
    """The console's ASGI app: the page's own three assets, the JSON API and the stream, behind the access guard."""
    app = FastAPI(title="nicol-app operator console", docs_url=None, redoc_url=None, openapi_url=None)
    _guard(app, access, bridge)
    _page_routes(app)
    _api_routes(app, bridge)
    _stream_route(app, bridge, access)
    return app


def _guard(app: FastAPI, access: Access, bridge: ConsoleBridge) -> None:
    """Host, token and Origin first (refusals not recorded: they are not the operator's, and a stranger must not
    write the study log); then a state-changing request must be JSON (refused and recorded)."""

    @app.middleware("http")
    async def guard(request: Request, call_next: Callable[[Request], Awaitable[Response]]) -> Response:
        changes_state = request.method not in ("GET", "HEAD")
        refused = access.refusal(request.headers, request.query_params, changes_state=changes_state)
        if refused is not None:
            return PlainTextResponse(refused[1] + "\n", status_code=refused[0])
        if changes_state and request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
            reason = "a request that changes the run is a JSON body (application/json)"
            bridge.refuse("None", reason)
            return PlainTextResponse(reason + "\n", 415, headers={"Connection": "close"})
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
            body = decoded_body(await bounded_body(request))
        except BodyRefusedError as refused:
            bridge.refuse("None" if refused.body is None else action_of(refused.body), str(refused))
            return _refusal(refused.status, str(refused))
        try:
            answer = bridge.submit(body)
        except RunBusyError as error:
            return _refusal(503, str(error))
        except OperatorError as error:
            return _refusal(409, str(error))
        return await _run_answer(answer, bridge.answer_timeout_s)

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


class BodyRefusedError(ValueError):
    """An operator request's body that is refused before its action is looked at: status and one line."""

    def __init__(self, status: int, reason: str, body: Any = None) -> None:
        super().__init__(reason)
        self.status = status
        self.body = body  # what could be read of it, for the log's action


def _refusal(status: int, reason: str) -> JSONResponse:
    """A refused operator request: one line; the connection closes after a body that may not have been read."""
    headers = {"Connection": "close"} if status == 413 else None
    return JSONResponse({"ok": False, "error": reason}, status_code=status, headers=headers)


async def bounded_body(request: Request, limit_bytes: int = MAX_BODY_BYTES) -> bytes:
    """The body, refused (413) as soon as it is known to be larger than `limit_bytes`: by its Content-Length before
    anything is read, or, chunked, as it arrives (the rest is never read)."""
    too_large = BodyRefusedError(413, f"the body is larger than {limit_bytes} bytes")
    declared = request.headers.get("content-length")
    if declared is not None and (not declared.isdigit() or len(declared) > 12 or int(declared) > limit_bytes):
        raise too_large
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit_bytes:
            raise too_large
    return bytes(body)


def _not_finite(text: str) -> Any:
    raise BodyRefusedError(400, f"the body holds {text[:30]}: not a finite number")


def _finite_float(text: str) -> float:
    value = float(text)
    return value if math.isfinite(value) else _not_finite(text)


def _bounded_int(text: str) -> int:
    return int(text) if len(text) <= MAX_NUMBER_DIGITS else _not_finite(text[:20] + "...")


def nesting_depth(text: bytes) -> int:
    """How deep the body's brackets go, strings left out (counted without parsing, so without recursion)."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in text:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return deepest


def decoded_body(body: bytes) -> Any:
    """The body as JSON: nesting bounded, numbers finite (NaN, Infinity, 1e309 and huge integers are refused)."""
    if nesting_depth(body) > MAX_NESTING:
        raise BodyRefusedError(400, f"the body is nested deeper than {MAX_NESTING} brackets")
    try:
        return json.loads(body, parse_float=_finite_float, parse_int=_bounded_int, parse_constant=_not_finite)
    except BodyRefusedError:
        raise
    except json.JSONDecodeError as error:
        raise BodyRefusedError(
            400, f"the body is not JSON: {error.msg} (line {error.lineno}, column {error.colno})"
        ) from None
    except ValueError as error:  # not UTF-8
        raise BodyRefusedError(400, f"the body is not JSON: {' '.join(str(error).split())[:80]}") from None


async def _run_answer(answer: Future[dict[str, Any]], timeout_s: float) -> JSONResponse:
    """Wait (without blocking the loop, bounded) for the run to apply the request at its next safe point; a request
    it has not taken by then is withdrawn (the run records that it was never applied)."""
    waited = asyncio.wrap_future(answer)
    done, _ = await asyncio.wait({waited}, timeout=timeout_s)
    if not done:
        if answer.cancel():
            return _refusal(504, f"the run did not take the action within {timeout_s:g} s: withdrawn, not applied")
        done, _ = await asyncio.wait({waited}, timeout=timeout_s)  # taken: being applied now
        if not done:
            return _refusal(504, f"the run took the action but did not answer within {2 * timeout_s:g} s")
    try:
        return JSONResponse(waited.result())
    except OperatorError as error:  # refused by the run (it moved on since the last state), and recorded
        return _refusal(409, str(error))
    except Exception as error:  # a fault of the run's, which ends it
        return _refusal(500, f"the run failed applying it: {' '.join(str(error).split())[:200]}")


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
            app,
            log_level="warning",
            lifespan="off",
            ws="auto",
            ws_max_size=MAX_BODY_BYTES,  # the stream only sends; nothing large is taken from a client
            timeout_graceful_shutdown=1,
            access_log=False,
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
    """The addresses to open: the bound one, or bound to every address, loopback and this machine's name."""
    query = f"?token={token}" if token else ""
    shown = [host] if not is_every_address(host) else ["127.0.0.1", socket.gethostname()]
    for name in shown:
        yield f"http://{f'[{name}]' if ':' in name else name}:{port}/{query}"
