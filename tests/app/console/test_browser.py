"""The console in a real browser: Debian's chromium, headless, driven by Playwright during a paced sim run.

It sees the tree's nodes and their statuses change, pauses and sees the robot clock stop, answers the decision
point and sees the tree take that branch, and saves a screenshot (NICOL_CONSOLE_SCREENSHOT=docs/console.png
writes the README's picture as well). Every wait is Playwright's bounded expect; the run, the server and the
browser are all gone when the test ends.
"""

from __future__ import annotations

import os
import re
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from nicol.app.console.bridge import ConsoleBridge
from nicol.app.console.live import LiveHook, Pacer
from nicol.app.console.net import listening_socket
from nicol.app.console.server import Access, ConsoleServer, create_app
from nicol.app.runner import ScenarioRun

from .conftest import DECISION_SCENARIO, small_cameras

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium")
WAIT_MS = 15_000


@pytest.fixture
def console_url(tmp_path: Path) -> Iterator[tuple[str, ScenarioRun]]:
    """A paced run with its console on a free loopback port, ticking in a thread of its own (as the CLI's main
    thread does); it starts paused, so the page is open before the robot moves."""
    cameras = None if os.environ.get("NICOL_CONSOLE_SCREENSHOT") else small_cameras()  # the README's: full size
    run = ScenarioRun(
        DECISION_SCENARIO,
        blackboard={"answer_within_s": 60.0},
        output_dir=tmp_path / "out",
        log_path=tmp_path / "log.jsonl",
        cameras=cameras,
    ).start()
    run.pause()
    bridge = ConsoleBridge(pace=1.0)
    bridge.attach(run)
    sock = listening_socket("127.0.0.1", 0)
    port = int(sock.getsockname()[1])
    server = ConsoleServer(create_app(bridge, Access.for_address("127.0.0.1", port, None)), sock).start()
    ticking = threading.Thread(target=run.run, kwargs={"on_tick": LiveHook(bridge, Pacer(1.0))}, daemon=True)
    ticking.start()
    try:
        yield f"http://127.0.0.1:{port}/", run
    finally:
        run.request_stop("the test ended")
        bridge.action_arrived.set()
        ticking.join(timeout=10)
        bridge.end(run)
        server.stop()
        run.close()
    assert not ticking.is_alive()


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make setup installs it)")
def test_the_page_follows_the_run_and_drives_it(console_url: tuple[str, ScenarioRun], tmp_path: Path) -> None:
    url, run = console_url
    expect = playwright_api.expect
    with playwright_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(url)
            expect(page.locator("#link")).to_have_text("live", timeout=WAIT_MS)
            say = page.locator("#tree li", has_text="say 'Hello ${greeting}.'")
            waiting = page.locator("#tree li", has_text="wait a moment")
            expect(waiting).to_have_attribute("data-status", "INVALID")
            expect(waiting.locator(".status")).to_have_text("not run yet")
            expect(page.locator("#run-status")).to_have_text("paused")
            expect(page.locator("#sim-time")).to_have_text("0.00")

            page.click("#resume")
            expect(say).to_have_attribute("data-status", "RUNNING", timeout=WAIT_MS)
            expect(say).to_have_attribute("data-status", "SUCCESS", timeout=WAIT_MS)
            expect(say.locator(".said")).to_have_text('said "Hello there."')  # the label keeps ${greeting}

            page.click("#pause")
            expect(page.locator("#run-status")).to_have_text("paused", timeout=WAIT_MS)
            stopped_at = page.locator("#sim-time").inner_text()
            states = page.evaluate("window.consoleStates")
            page.wait_for_function(f"window.consoleStates >= {states + 3}", timeout=WAIT_MS)  # time goes by
            expect(page.locator("#sim-time")).to_have_text(stopped_at)
            assert run.paused

            page.click("#resume")
            expect(page.locator("#sim-time")).not_to_have_text(stopped_at, timeout=WAIT_MS)
            expect(page.locator("#decision")).to_be_visible(timeout=WAIT_MS)
            expect(page.locator("#question")).to_have_text("Is the person ready?")
            expect(page.locator("#tree li", has_text="ready?")).to_have_attribute("data-status", "RUNNING")
            page.fill("#say-text", "One moment, please.")
            page.click("#say-form button")
            expect(page.locator("#timeline")).to_contain_text("utterance One moment, please.", timeout=WAIT_MS)
            page.wait_for_function(
                "document.querySelector(\"#cameras img[data-camera='overview']\").naturalWidth > 0", timeout=WAIT_MS
            )
            page.wait_for_function("document.querySelector('#face').naturalWidth > 0", timeout=WAIT_MS)
            page.screenshot(path=str(tmp_path / "console.png"))
            if os.environ.get("NICOL_CONSOLE_SCREENSHOT"):
                page.screenshot(path=os.environ["NICOL_CONSOLE_SCREENSHOT"])
            page.click("#options button[data-option='yes']")

            expect(page.locator("#tree li", has_text="go on")).to_have_attribute(
                "data-status", "SUCCESS", timeout=WAIT_MS
            )
            expect(page.locator("#run-status")).to_have_text("success", timeout=WAIT_MS)
            expect(page.locator("#timeline")).to_contain_text(re.compile(r"ready\?: answered yes \(operator\)"))
        finally:
            browser.close()
    assert run.blackboard.get("ready") == "yes"
    assert (tmp_path / "console.png").stat().st_size > 10_000
