"""`nicol-app bench console`: what the console costs a tick: the same run with it and without it.

The same seeded scenario run (the handover by default, as fast as it goes) is ticked without the console, then
with it (operator actions applied, the state published, every record streamed to a WebSocket client that reads
it over loopback, in the same process as a browser's would be in another), and, with `--cameras`, with a page
also asking for the left eye's picture twice a second; the ways take turns `--repeats` times so slow drifts of a
shared machine hit each. The figure is the per-tick wall time of each way, mean and median.
"""

from __future__ import annotations

import statistics
import threading
import time
import urllib.request
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from nicol.app.console.bridge import ConsoleBridge
from nicol.app.console.net import listening_socket
from nicol.app.runner import ScenarioRun

HANDOVER = Path("scenarios/handover.yaml")
_console = Console(highlight=False)


class _StreamReader:
    """A WebSocket client reading every message the console streams, in a thread of its own."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self._socket = connect(url, open_timeout=10)
        self.messages = 0
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for _ in self._socket:
                self.messages += 1
        except ConnectionClosed:
            return

    def close(self) -> None:
        self._socket.close()
        self._thread.join(timeout=5)


class _PicturePoller:
    """A page asking for a camera picture every `interval_s`, while `on` is set."""

    def __init__(self, url: str, interval_s: float = 0.5) -> None:
        self.on = threading.Event()
        self._stop = threading.Event()
        self._url, self._interval_s = url, interval_s
        self.pictures = 0
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()

    def _poll(self) -> None:
        while not self._stop.wait(self._interval_s):
            if self.on.is_set():
                with urllib.request.urlopen(self._url, timeout=5) as answer:
                    self.pictures += answer.status == 200

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def measure_run(scenario: Path, ticks: int, kind: str) -> list[float]:
    """Per-tick wall seconds of one run: "off" (no console), "stream" (a stream client connected) or
    "stream+cameras" (and a page showing the left eye)."""
    from nicol.app.console.server import Access, ConsoleServer, create_app

    times: list[float] = []
    with ScenarioRun(scenario) as run:
        bridge: ConsoleBridge | None = None
        if kind != "off":
            bridge = ConsoleBridge(pace=0.0)
            bridge.attach(run)
            sock = listening_socket("127.0.0.1", 0)
            port = int(sock.getsockname()[1])
            server = ConsoleServer(create_app(bridge, Access.for_address("127.0.0.1", port, None)), sock).start()
            reader = _StreamReader(f"ws://127.0.0.1:{port}/api/stream")
            poller = _PicturePoller(f"http://127.0.0.1:{port}/api/camera/left_eye.jpg")
            if kind == "stream+cameras":
                poller.on.set()
        try:
            while run.ticks < ticks and not run.done:
                start_s = time.perf_counter()
                run.tick()
                if bridge is not None:
                    bridge.after_tick(run)
                times.append(time.perf_counter() - start_s)
        finally:
            if bridge is not None:
                poller.close()
                bridge.end(run)
                reader.close()
                server.stop()
                _console.print(
                    f"{kind}: {run.ticks} ticks, {run.sim_time_s:.1f} s of robot time; the stream client "
                    f"read {reader.messages} messages, the page {poller.pictures} pictures"
                )
    return times


def measure(scenario: Path, ticks: int, repeats: int, cameras: bool) -> dict[str, list[float]]:
    """The same seeded run, `repeats` times each way, the ways taking turns (so slow drifts hit both)."""
    kinds = ["off", "stream", *(["stream+cameras"] if cameras else [])]
    times: dict[str, list[float]] = {kind: [] for kind in kinds}
    for _ in range(repeats):
        for kind in kinds:
            times[kind].extend(measure_run(scenario, ticks, kind))
    return times


def bench_console(
    scenario: Annotated[Path, typer.Option("--scenario", help="the scenario to tick")] = HANDOVER,
    ticks: Annotated[int, typer.Option("--ticks", help="ticks of each run")] = 600,
    repeats: Annotated[int, typer.Option("--repeats", help="runs each way, taking turns")] = 2,
    cameras: Annotated[bool, typer.Option("--cameras", help="also blocks with a page showing a camera")] = False,
) -> None:
    """Tick time with the operator console open (a stream client connected) against without it, in one run."""
    times = measure(scenario, ticks, repeats, cameras)
    base_mean_s = statistics.fmean(times["off"])
    base_median_s = statistics.median(times["off"])
    table = Table(title=f"operator console: tick wall time, {scenario.name}")
    for column in ("console", "ticks", "mean", "median", "overhead (mean / median)", "target"):
        table.add_column(column, justify="left" if column == "console" else "right")
    for kind, values in times.items():
        mean_s, median_s = statistics.fmean(values), statistics.median(values)
        overhead = (
            "-"
            if kind == "off"
            else (f"{100 * (mean_s / base_mean_s - 1):+.1f} % / {100 * (median_s / base_median_s - 1):+.1f} %")
        )
        table.add_row(
            kind,
            str(len(values)),
            f"{1000 * mean_s:.2f} ms",
            f"{1000 * median_s:.2f} ms",
            overhead,
            "<= 10 %" if kind == "stream" else "-",
        )
    _console.print(table)
    _console.print(f"median without the console: {1000 * base_median_s:.2f} ms")
