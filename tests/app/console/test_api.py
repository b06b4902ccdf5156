"""The console's API through the framework's test client: state, operator actions (4xx when they do not apply),
the live stream, pictures, and the guards (Host, Origin, token, JSON only, nothing but the page's own files)."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image
from starlette.websockets import WebSocketDisconnect

from nicol.app.console.bridge import ConsoleBridge, Frame
from nicol.app.console.server import Access, create_app
from nicol.app.runner import ScenarioRun

from .conftest import at_decision, between_ticks

BASE = "http://127.0.0.1:8765"


@pytest.fixture
def bridge(decision_run: ScenarioRun) -> ConsoleBridge:
    bridge = ConsoleBridge(pace=1.0)
    bridge.attach(decision_run)
    return bridge


@pytest.fixture
def client(bridge: ConsoleBridge) -> Iterator[TestClient]:
    with TestClient(create_app(bridge, Access.for_address("127.0.0.1", 8765, None)), base_url=BASE) as client:
        yield client


def _post(client: TestClient, body: Any, **headers: str) -> Any:
    return client.post("/api/operator", json=body, headers=headers)


def test_state_has_the_documented_fields(client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge) -> None:
    decision_run.tick()
    bridge.publish(decision_run, force=True)
    state = client.get("/api/state").json()
    assert {"scenario", "status", "sim_time_s", "paused", "nodes", "blackboard"} <= set(state)
    assert state["scenario"] == "console_check" and state["status"] == "running" and state["paused"] is False
    assert state["sim_time_s"] == pytest.approx(0.05)
    assert state["nodes"][0] == {
        "id": "n0",
        "label": "sequence",
        "status": "RUNNING",
        "shown": "running",
        "depth": 0,
        "kind": "SequenceNode",
        "message": "",
    }
    assert {node["label"] for node in state["nodes"]} >= {"wait a moment", "ready?", "branch"}
    waiting = next(node for node in state["nodes"] if node["label"] == "wait a moment")
    assert waiting["status"] == "INVALID" and waiting["shown"] == "not run yet"
    assert state["running_path"] == ["n0", "n1"]


def test_choose_goes_through_the_run_and_the_tree_takes_that_branch(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    refused = _post(client, {"action": "choose", "option": "yes"})
    assert refused.status_code == 409 and refused.json()["error"] == "no decision is waiting for an answer"
    decision_run.tick_until(at_decision)
    bridge.publish(decision_run, force=True)
    assert client.get("/api/state").json()["decision"]["options"] == ["yes", "no"]
    assert _post(client, {"action": "choose", "option": "maybe"}).status_code == 409
    accepted = between_ticks(bridge, decision_run, lambda: _post(client, {"action": "choose", "option": "yes"}))
    assert accepted.status_code == 200 and accepted.json() == {"ok": True, "action": "choose", "changed": "ready?: yes"}
    decision_run.run()
    assert decision_run.summary().status == "success" and decision_run.blackboard.get("ready") == "yes"


def test_pause_through_the_api_stops_the_clock(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    decision_run.tick()
    assert _post(client, {"action": "resume"}).status_code == 409
    assert between_ticks(bridge, decision_run, lambda: _post(client, {"action": "pause"})).status_code == 200
    clock_s = decision_run.sim_time_s
    decision_run.tick()
    bridge.after_tick(decision_run)
    state = client.get("/api/state").json()
    assert state["paused"] is True and state["status"] == "paused" and state["sim_time_s"] == pytest.approx(clock_s)


@pytest.mark.parametrize(
    "body",
    [
        {"action": "dance"},
        {"action": "succeed"},
        {"action": "succeed", "node": "ready?"},
        {"action": "say", "text": ""},
        [1, 2],
        {"action": "expression", "expression": "smug"},
    ],
)
def test_actions_that_do_not_apply_are_4xx_with_one_line(client: TestClient, body: Any) -> None:
    answer = _post(client, body)
    assert 400 <= answer.status_code < 500
    assert "\n" not in answer.json()["error"]


def test_a_body_that_is_not_json_is_refused(client: TestClient) -> None:
    form = client.post("/api/operator", data={"action": "estop"})  # what a form on another page could send
    assert form.status_code == 415
    broken = client.post("/api/operator", content=b"{", headers={"Content-Type": "application/json"})
    assert broken.status_code == 400


def test_another_pages_origin_and_a_foreign_host_are_refused(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    assert _post(client, {"action": "estop"}, Origin="http://evil.example").status_code == 403
    own_page = between_ticks(bridge, decision_run, lambda: _post(client, {"action": "pause"}, Origin=BASE))
    assert own_page.status_code == 200
    assert client.get("/api/state", headers={"Host": "evil.example:8765"}).status_code == 421
    assert decision_run.robot.estop_reason() is None


def test_a_token_is_needed_on_every_request_and_the_stream(bridge: ConsoleBridge, decision_run: ScenarioRun) -> None:
    access = Access.for_address("192.0.2.7", 8765, "s3cret")
    with TestClient(create_app(bridge, access), base_url="http://192.0.2.7:8765") as client:
        assert client.get("/api/state").status_code == 401
        assert client.get("/").status_code == 401
        assert _post(client, {"action": "pause"}).status_code == 401
        assert _post(client, {"action": "pause"}, **{"X-Console-Token": "wrong"}).status_code == 401
        assert client.get("/api/state?token=s3cret").status_code == 200
        assert client.get("/api/state", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        with_token = between_ticks(
            bridge, decision_run, lambda: _post(client, {"action": "pause"}, **{"X-Console-Token": "s3cret"})
        )
        assert with_token.status_code == 200
        with pytest.raises(WebSocketDisconnect), client.websocket_connect("ws://192.0.2.7:8765/api/stream") as socket:
            socket.receive_json()
        with client.websocket_connect("ws://192.0.2.7:8765/api/stream?token=s3cret") as socket:
            assert socket.receive_json()["type"] == "state"


def test_only_the_pages_own_files_are_served(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "operator console" in page.text
    assert client.get("/console.js").headers["content-type"].startswith("text/javascript")
    assert client.get("/console.css").status_code == 200
    outside = [
        "/pyproject.toml",
        "/../pyproject.toml",
        "/assets/index.html",
        "/console.js/../server.py",
        "/api/camera/..%2F..%2Fpyproject.toml.jpg",
        "/api/camera/table.jpg",
        "/%2e%2e/etc/passwd",
    ]
    for path in outside:
        assert client.get(path).status_code == 404, path


def test_the_stream_sends_the_state_then_every_record(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    with client.websocket_connect("ws://127.0.0.1:8765/api/stream") as socket:
        first = socket.receive_json()
        assert first["type"] == "state" and first["state"]["scenario"] == "console_check"
        decision_run.operator({"action": "say", "text": "Hello from the operator."})
        bridge.after_tick(decision_run)
        kinds = []
        while "operator" not in kinds:
            message = socket.receive_json()
            if message["type"] == "records":
                kinds.extend(record["type"] for record in message["records"])
                cues = [record for record in message["records"] if record["type"] == "cue"]
                assert all(record["source"] == "operator" for record in cues)
        assert kinds[-2:] == ["cue", "operator"]
        bridge.end(decision_run)
        while (message := socket.receive_json())["type"] != "end":
            pass


def test_camera_pictures_are_rendered_only_when_asked_for(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    decision_run.tick()
    bridge.after_tick(decision_run)
    assert client.get("/api/camera/left_eye.jpg").status_code == 204  # asked for now, rendered between ticks
    decision_run.tick()
    bridge.after_tick(decision_run)
    picture = client.get("/api/camera/left_eye.jpg")
    assert picture.status_code == 200 and picture.content[:2] == b"\xff\xd8"
    face = client.get("/api/face.png")
    assert face.status_code == 200 and face.content[:4] == b"\x89PNG"


def test_each_console_serves_its_own_run_s_pictures(monkeypatch: pytest.MonkeyPatch) -> None:
    """Frame numbers start afresh with each run (a study's trials): a console never serves an earlier one's."""
    served = []
    for shade in (0, 255):
        bridge = ConsoleBridge()
        bridge.camera_names = ("left_eye",)
        frame = Frame(1, np.full((8, 8, 3), shade, dtype=np.uint8))
        monkeypatch.setattr(bridge, "frame", lambda camera, frame=frame: frame)
        with TestClient(create_app(bridge, Access.for_address("127.0.0.1", 8765, None)), base_url=BASE) as client:
            served.append(np.asarray(Image.open(io.BytesIO(client.get("/api/camera/left_eye.jpg").content))))
    assert served[0].max() < 30 and served[1].min() > 225


def test_a_camera_preview_has_fewer_pixels_and_the_same_view(decision_run: ScenarioRun) -> None:
    camera = decision_run.robot.cameras["overview"]
    preview = camera.preview(32)
    assert preview.capture().shape == (24, 32, 3) and camera.capture().shape == (48, 64, 3)
    assert camera.preview(64) is camera


ANNOUNCEMENTS = """\
scenario: two announcements
tick_rate_hz: 20
blackboard: {announce_text: Hello.}
tree:
  sequence:
    - say: "${announce_text}"
    - set: {key: announce_text, value: Here it comes.}
    - name: again
      say: "${announce_text}"
    - sequence:
        - wait: 0.1
        - fail: the cup is not there
"""


def test_the_node_table_shows_the_words_said_what_has_not_run_and_why_the_last_failure_failed(
    tmp_path: Path,
) -> None:
    scenario = tmp_path / "announce.yaml"
    scenario.write_text(ANNOUNCEMENTS, encoding="utf-8")
    with ScenarioRun(scenario, output_dir=tmp_path / "out") as run:
        bridge = ConsoleBridge()
        bridge.attach(run)
        nodes = {node["label"]: node for node in bridge.state()["nodes"]}
        assert nodes["again"]["shown"] == "not run yet" and "said" not in nodes["again"]
        run.tick_until(lambda r: r.node("again").status.name == "SUCCESS")
        bridge.publish(run, force=True)
        nodes = {node["label"]: node for node in bridge.state()["nodes"]}
        assert nodes["say '${announce_text}'"]["said"] == "Hello." and nodes["again"]["said"] == "Here it comes."
        assert nodes["fail 'the cup is not there'"]["shown"] == "not run yet"
        run.run()
        bridge.publish(run, force=True)
        failure = bridge.state()["last_failure"]
    assert failure["node"] == "sequence" and failure["reason"] == "the cup is not there"


def test_a_blackboard_value_that_is_not_finite_is_shown_as_text(
    client: TestClient, decision_run: ScenarioRun, bridge: ConsoleBridge
) -> None:
    """JSON has no NaN or infinity: a blackboard holding one answered 500 and the page lost the run's state."""
    decision_run.blackboard.set("distance_m", float("nan"))
    decision_run.blackboard.set("reach_m", np.array([float("inf"), 0.5]))
    decision_run.tick()
    bridge.publish(decision_run, force=True)
    answer = client.get("/api/state")
    assert answer.status_code == 200
    shown = answer.json()["blackboard"]
    assert shown["distance_m"] == "nan" and shown["reach_m"] == ["inf", 0.5]
