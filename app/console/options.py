"""The console's command-line options, declared once for every command that can serve it (`run`, `study run`)."""

from __future__ import annotations

from typing import Annotated

import typer

CONSOLE_PORT = 8765  # the console's address when none is asked for: http://127.0.0.1:8765
ConsoleFlag = Annotated[
    bool, typer.Option("--console", help="serve the operator console (docs/console.md) while the run goes on")
]
ConsolePort = Annotated[int, typer.Option("--console-port", help="the console's port (0: any free)")]
ConsoleHost = Annotated[
    str,
    typer.Option(
        "--console-host", help="the console's address (0.0.0.0: every address); any but loopback needs a token"
    ),
]
ConsoleToken = Annotated[
    str | None, typer.Option("--console-token", help="needed on every console request (generated off loopback)")
]
Pace = Annotated[
    float | None,
    typer.Option("--pace", help="sim only: sim time per wall second (console default 1.0; 0: as fast as possible)"),
]
