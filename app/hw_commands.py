"""`nicol-app hw scan`: which servos answer on a port (the bus benchmark is the lab's, `nicol.lab.bus_bench`)."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from nicol.config.errors import ConfigError
from nicol.hardware.real.dynamixel_bus import DEFAULT_BAUD_RATE, MAX_SERVO_ID, DynamixelBus

hw_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)


def parse_id_ranges(text: str) -> list[int]:
    """`1-6,30-38,19` -> the IDs, each within 0..252."""
    ids: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                low_text, high_text = part.split("-", 1)
                low, high = int(low_text), int(high_text)
            else:
                low = high = int(part)
        except ValueError:
            raise ConfigError(f"expected IDs like 1-6,30-38, got {text!r}", field="--ids") from None
        if not 0 <= low <= high <= MAX_SERVO_ID:
            raise ConfigError(f"IDs must be within 0..{MAX_SERVO_ID} and ranges low-high, got {part!r}", field="--ids")
        ids.extend(range(low, high + 1))
    return list(dict.fromkeys(ids))


@hw_app.command("scan")
def scan(
    port: Annotated[str, typer.Option("--port", help="serial device of the bus, e.g. /dev/ttyUSB0")],
    ids: Annotated[str, typer.Option("--ids", help="IDs to ping, e.g. 1-6,30-38")] = f"0-{MAX_SERVO_ID}",
    baud_rate: Annotated[int, typer.Option("--baud", help="baud rate [bit/s]")] = DEFAULT_BAUD_RATE,
    timeout_s: Annotated[float, typer.Option("--timeout-s", help="wait per ID for a reply [s]")] = 0.034,
) -> None:
    """Ping servo IDs on one DYNAMIXEL Protocol 2.0 bus and list the models and firmware that answer."""
    wanted = parse_id_ranges(ids)
    if timeout_s <= 0:
        raise ConfigError(f"must be > 0 s, got {timeout_s}", field="--timeout-s")
    with DynamixelBus(port, baud_rate, reply_timeout_s=timeout_s) as bus:
        found = bus.scan(wanted)
    if not found:
        _console.print(f"no servo answered on {port} at {baud_rate} bit/s (IDs {ids})")
        raise typer.Exit(1)
    table = Table(title=f"servos on {port} at {baud_rate} bit/s")
    for column in ("ID", "model number", "model", "firmware"):
        table.add_column(column, justify="right" if column != "model" else "left")
    for result in found:
        firmware = "-" if result.firmware_version is None else str(result.firmware_version)
        table.add_row(str(result.dxl_id), str(result.model_number), result.model or "unknown", firmware)
    _console.print(table)
