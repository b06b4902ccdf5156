"""`POST /api/operator` as a script or a hostile page would use it: every refusal is one line and one record of
the study log, bodies and nesting are bounded, numbers are finite, and the answer comes once the run applied the
action (or refused it) at its next safe point, with what changed. The Host check off loopback as an ASGI app."""

from __future__ import annotations

import http.client
import json
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from nicol.app.console.bridge import ConsoleBridge
from nicol.app.console.live import LiveHook, Pacer
from nicol.app.console.net import listening_socket
from nicol.app.console.server import MAX_BODY_BYTES, MAX_NESTING, Access, ConsoleServer, create_app, urls
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import read_log

from .conftest import DECISION_SCENARIO, small_cameras

BASE = "http://127.0.0.1:8765"
JSON = {"Content-Type": "application/json"}
WAIT_S = 10.0


@pytest.fixture
def bridge(decision_run: ScenarioRun) -> ConsoleBridge:
    bridge = ConsoleBridge(pace=1.0)
    bridge.attach(decision_run)
    return bridge


@pytest.fixture
def client(bridge: ConsoleBridge) -> Iterator[TestClient]:
    with TestClient(create_app(bridge, Access.for_address("127.0.0.1", 8765, None)), base_url=BASE) as client:
        yield client


def _refused_records(run: ScenarioRun, log: Path) -> list[dict[str, Any]]:
    run.close()
    return [record for record in read_log(log) if record["type"] == "operator" and "refused" in record]


def _one_line(answer: Any) -> str:
    error = answer.json()["error"]
    assert isinstance(error, str) and error and "\n" not in error and "Traceback" not in error
    return error


NESTED = b"[" * 3000 + b"]" * 3000
REFUSED_BODIES: list[tuple[bytes, int, str]] = [
    (b"{", 400, "the body is not JSON"),
    (b'{"action": "dance"}', 409, "unknown action 'dance'"),
    (b'{"action": "resume"}', 409, "the run is not paused"),
    (b'{"action": "choose", "option": "yes"}', 409, "no decision is waiting for an answer"),
    (b'{"action": "look_at", "target": [1e309, 0, 0]}', 400, "not a finite number"),
    (b'{"action": "look_at", "target": [NaN, 0, 0]}', 400, "not a finite number"),
    (b'{"action": "look_at", "target": [-Infinity, 0, 0]}', 400, "not a finite number"),
    (b'{"action": "look_at", "target": [1' + b"0" * 400 + b", 0, 0]}", 400, "not a finite number"),
    (NESTED, 400, f"nested deeper than {MAX_NESTING}"),
    (b'{"action": "say", "text": "' + b"a" * (MAX_BODY_BYTES + 1) + b'"}', 413, "larger than"),
]


def test_a_thousand_refused_requests_are_a_thousand_records_of_the_log(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge, tmp_path: Path
) -> None:
    for number in range(1000):
        body, status, reason = REFUSED_BODIES[number % len(REFUSED_BODIES)]
        answer = client.post("/api/operator", content=body, headers=JSON)
        assert answer.status_code == status, body[:60]
        assert reason in _one_line(answer)
    bridge.after_tick(decision_run)  # the run's thread writes them, between two ticks
    refused = _refused_records(decision_run, tmp_path / "log.jsonl")
    assert len(refused) == 1000
    for number, record in enumerate(refused):
        assert REFUSED_BODIES[number % len(REFUSED_BODIES)][2] in record["refused"]
        assert isinstance(record["tick"], int) and "\n" not in record["refused"]
    assert [record["action"] for record in refused[:4]] == ["None", "dance", "resume", "choose"]


def test_a_body_that_is_not_json_is_a_record_too(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge, tmp_path: Path
) -> None:
    answer = client.post("/api/operator", data={"action": "estop"})
    assert answer.status_code == 415
    bridge.after_tick(decision_run)
    assert [record["refused"] for record in _refused_records(decision_run, tmp_path / "log.jsonl")] == [
        "a request that changes the run is a JSON body (application/json)"
    ]


@pytest.mark.parametrize(("body", "status", "reason"), REFUSED_BODIES[4:])
def test_a_body_out_of_bounds_is_4xx_and_never_queued(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge, body: bytes, status: int, reason: str
) -> None:
    answer = client.post("/api/operator", content=body, headers=JSON)
    assert answer.status_code == status and reason in _one_line(answer)
    bridge.after_tick(decision_run)
    assert not [event for event in decision_run.events.of_kind("cue") if event.fields.get("source") == "operator"]
    assert all("refused" in event.fields for event in decision_run.events.of_kind("operator"))


def test_a_chunked_body_is_bounded_too(client: TestClient) -> None:
    def chunks() -> Iterator[bytes]:
        for _ in range(10 * MAX_BODY_BYTES // 4096):
            yield b" " * 4096

    answer = client.post("/api/operator", content=chunks(), headers=JSON)  # no Content-Length: chunked
    assert answer.status_code == 413 and "larger than" in _one_line(answer)


def test_a_request_the_run_does_not_take_in_time_is_withdrawn(decision_run: ScenarioRun, tmp_path: Path) -> None:
    """Nobody ticks: the console answers 504 after its bound, and the run, when it gets there, does not pause."""
    bridge = ConsoleBridge(pace=1.0, answer_timeout_s=0.05)
    bridge.attach(decision_run)
    with TestClient(create_app(bridge, Access.for_address("127.0.0.1", 8765, None)), base_url=BASE) as client:
        answer = client.post("/api/operator", json={"action": "pause"})
    assert answer.status_code == 504 and "withdrawn" in _one_line(answer)
    bridge.after_tick(decision_run)
    assert not decision_run.paused
    refused = _refused_records(decision_run, tmp_path / "log.jsonl")
    assert [(record["action"], "withdrawn" in record["refused"]) for record in refused] == [("pause", True)]


@pytest.fixture
def live_console(tmp_path: Path) -> Iterator[tuple[int, ScenarioRun]]:
    """The real server on a free loopback port beside a paced run ticking in a thread of its own (as the CLI's
    main thread does); it starts paused."""
    run = ScenarioRun(
        DECISION_SCENARIO,
        blackboard={"answer_within_s": 60.0},
        output_dir=tmp_path / "out",
        log_path=tmp_path / "log.jsonl",
        cameras=small_cameras(),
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
        yield port, run
    finally:
        run.request_stop("the test ended")
        bridge.action_arrived.set()
        ticking.join(timeout=WAIT_S)
        bridge.end(run)
        server.stop()
        run.close()
    assert not ticking.is_alive()


def _request(port: int, method: str, path: str, body: Any = None) -> tuple[int, Any]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=WAIT_S)
    try:
        payload = None if body is None else json.dumps(body)
        connection.request(method, path, body=payload, headers=JSON if body is not None else {})
        answer = connection.getresponse()
        return answer.status, json.loads(answer.read())
    finally:
        connection.close()


def test_the_answer_comes_once_the_run_applied_it(live_console: tuple[int, ScenarioRun]) -> None:
    port, run = live_console
    status, resumed = _request(port, "POST", "/api/operator", {"action": "resume"})
    assert status == 200 and resumed == {"ok": True, "action": "resume", "changed": "resumed at 0.00 s"}
    status, paused = _request(port, "POST", "/api/operator", {"action": "pause"})
    assert status == 200 and paused["action"] == "pause" and paused["changed"].startswith("paused at ")
    paused_at_s = float(paused["changed"].removeprefix("paused at ").removesuffix(" s"))
    _, state = _request(port, "GET", "/api/state")
    assert state["paused"] is True and state["status"] == "paused"
    assert state["sim_time_s"] == pytest.approx(paused_at_s, abs=0.006)
    _, later = _request(port, "GET", "/api/state")
    assert later["sim_time_s"] == state["sim_time_s"] and run.paused
    status, refused = _request(port, "POST", "/api/operator", {"action": "pause"})
    assert status == 409 and refused == {"ok": False, "error": "the run is paused already"}


def _raw_exchange(port: int, head: bytes, body: bytes = b"") -> str:
    with socket.create_connection(("127.0.0.1", port), timeout=WAIT_S) as connection:
        connection.sendall(head + body)
        answer = b""
        while chunk := connection.recv(65536):
            answer += chunk
    return answer.decode("latin-1")


def test_the_real_server_refuses_a_large_body_before_reading_it(live_console: tuple[int, ScenarioRun]) -> None:
    port, run = live_console
    head = f"POST /api/operator HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
    declared = _raw_exchange(port, f"{head}Content-Length: {100 * 1024 * 1024}\r\n\r\n".encode(), b"{")
    assert declared.startswith("HTTP/1.1 413") and "larger than" in declared
    chunk = b"%x\r\n%s\r\n" % (65536, b" " * 65536)  # two of them, and never the last: answered all the same
    chunked = _raw_exchange(port, f"{head}Transfer-Encoding: chunked\r\n\r\n".encode(), chunk * 2)
    assert chunked.startswith("HTTP/1.1 413") and "larger than" in chunked
    assert run.paused and not run.done


@pytest.mark.parametrize("bound", ["0.0.0.0", "::"])
def test_bound_to_every_address_the_machines_own_names_get_through(bridge: ConsoleBridge, bound: str) -> None:
    access = Access.for_address(bound, 8765, "s3cret")
    token = {"x-console-token": "s3cret"}  # as the framework gives headers: lower case
    own = ["127.0.0.1:8765", "localhost:8765", "[::1]:8765", f"{socket.gethostname()}:8765", "LOCALHOST.:8765"]
    own += [f"{address}:8765" for address in _own_addresses()]
    foreign = ["evil.example:8765", "127.0.0.1:9999", "192.0.2.1:8765", "[2001:db8::1]:8765", "", "127.0.0.1"]
    with TestClient(create_app(bridge, access), base_url="http://127.0.0.1:8765") as client:
        for host in own:
            assert client.get("/api/state", headers={"Host": host, **token}).status_code == 200, host
            assert access.refusal({"host": host, "origin": f"http://{host}", **token}, {}, changes_state=True) is None
        for host in foreign:
            assert client.get("/api/state", headers={"Host": host, **token}).status_code == 421, host
        assert client.get("/api/state", headers={"Host": "127.0.0.1:8765"}).status_code == 401
        for url in urls(bound, 8765, "s3cret"):  # what the console prints gets through
            assert client.get(url.replace("/?", "/api/state?")).status_code == 200, url
        evil = {"host": "127.0.0.1:8765", "origin": "http://evil.example:8765", **token}
        assert access.refusal(evil, {}, changes_state=True) == (
            403,
            "refused: a request from another page (http://evil.example:8765)",
        )


def _own_addresses() -> list[str]:
    """This machine's non-loopback addresses that its own name resolves to (none on some machines)."""
    try:
        found = socket.getaddrinfo(socket.gethostname(), None, proto=socket.IPPROTO_TCP)
    except OSError:
        return []
    addresses = {str(item[4][0]) for item in found if "%" not in str(item[4][0])}
    return [f"[{address}]" if ":" in address else address for address in sorted(addresses)]


def test_the_console_socket_is_tcp_so_each_answer_goes_out_at_once() -> None:
    """The event loop sets TCP_NODELAY only on a socket named TCP: without it an answer on a kept-alive connection
    waited ~40 ms for the client's delayed ACK (1,000 refused requests took 48 s, now about 4 s)."""
    sock = listening_socket("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
    finally:
        sock.close()
