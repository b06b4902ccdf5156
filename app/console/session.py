"""`nicol-app run --console` and `--pace`: the options checked, the server started beside the run, stopped after.

Every mistake is one line before the robot is built (exit 2): a negative pace, a pace on a backend with a clock
of its own, a non-loopback address without a token (one is generated and printed then), a port in use.
"""

from __future__ import annotations

import secrets
import socket
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from nicol.app.console.bridge import ConsoleBridge
from nicol.app.console.live import LiveHook, Pacer
from nicol.app.console.net import is_loopback, listening_socket
from nicol.app.console.options import CONSOLE_PORT
from nicol.config.errors import ConfigError

if TYPE_CHECKING:
    from nicol.app.console.server import ConsoleServer
    from nicol.app.runner import ScenarioRun

CONSOLE_PACE = 1.0  # a console run on the simulator follows real time unless told otherwise


@dataclass(frozen=True)
class ConsoleOptions:
    enabled: bool = False
    host: str = "127.0.0.1"
    port: int = CONSOLE_PORT
    token: str | None = None
    pace: float | None = None  # None: 1.0 with the console on the simulator, else as fast as possible


def chosen_pace(options: ConsoleOptions, backend: str) -> float:
    if options.pace is not None:
        if options.pace != options.pace or options.pace < 0:  # NaN or negative
            raise ConfigError(f"must be 0 (as fast as possible) or more, not {options.pace:g}", field="--pace")
        if backend != "sim" and options.pace != 0:
            raise ConfigError(
                f"applies to the simulator only: the {backend} backend runs on its own clock", field="--pace"
            )
        return options.pace
    return CONSOLE_PACE if options.enabled and backend == "sim" else 0.0


def needed_token(
    host: str, given: str | None, generate: Callable[[], str] = lambda: secrets.token_urlsafe(18)
) -> str | None:
    """The token the console asks for: the one given; on an address other than loopback, a generated one."""
    if given is not None and not given.strip():
        raise ConfigError("is empty", field="--console-token")
    if given is None and not is_loopback(host):
        return generate()
    return given


class ConsoleSession:
    """Checks the options and binds the port at once; `start(run)` serves the page, `close()` stops it."""

    def __init__(self, options: ConsoleOptions, backend: str, say: Callable[[str], None] = print) -> None:
        self.options = options
        self.pace = chosen_pace(options, backend)
        self._say = say
        self.token = needed_token(options.host, options.token) if options.enabled else options.token
        if not 0 <= options.port <= 65535:
            raise ConfigError(f"{options.port} is not a port (0..65535)", field="--console-port")
        self._socket: socket.socket | None = None
        if options.enabled:
            self._socket = listening_socket(options.host, options.port)
        self.bridge: ConsoleBridge | None = None
        self.server: ConsoleServer | None = None

    def hook(self, then: Callable[[ScenarioRun], None] | None = None) -> Callable[[ScenarioRun], None] | None:
        pacer = Pacer(self.pace) if self.pace > 0 else None
        if self.bridge is None and pacer is None:
            return then
        return LiveHook(self.bridge, pacer, then)

    def start(self, run: ScenarioRun) -> None:
        if self._socket is None:
            return
        from nicol.app.console.server import Access, ConsoleServer, create_app, urls  # the web stack, when asked for

        self.bridge = ConsoleBridge(pace=self.pace)
        self.bridge.attach(run)
        port = int(self._socket.getsockname()[1])
        access = Access.for_address(self.options.host, port, self.token)
        self.server = ConsoleServer(create_app(self.bridge, access), self._socket).start()
        for url in urls(self.options.host, port, self.token):
            self._say(f"operator console: {url}")
        if self.token is not None and self.options.token is None:
            self._say("(a token was generated for this address: every request and the stream need it)")

    def close(self, run: ScenarioRun | None = None) -> None:
        if self.bridge is not None and run is not None:
            self.bridge.end(run)
        if self.server is not None:
            self.server.stop()
            self.server = None
        elif self._socket is not None:
            self._socket.close()
        self._socket = None
