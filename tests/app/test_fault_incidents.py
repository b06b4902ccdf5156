"""A part's fault during a scenario on the emulated robot: an incident in the run's summary at the time of the
fault, naming the part; the node that drives the part fails with the part in its reason, unless the scenario lists
the part in `optional_parts` (the face), when the run goes on."""

from __future__ import annotations

from pathlib import Path

from nicol.app.runner import Incident, RunSummary, ScenarioRun
from nicol.hardware.emulated.robot import EmulatedRobot

NOTICED_WITHIN_S = 0.5
FACES = """\
scenario: faces
{optional}
tree:
  sequence:
    - show_expression: {{expression: happiness, morph_steps: 1}}
    - wait: 1.0
    - show_expression: {{expression: sadness, morph_steps: 1}}
    - say: That is all.
"""
GAZE = """\
scenario: gaze
tree:
  sequence:
    - look_at: [0.9, 0.4, 1.4]
    - say: There.
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _emulated(run: ScenarioRun) -> EmulatedRobot:
    assert isinstance(run.robot, EmulatedRobot)
    return run.robot


def _part_faults(incidents: tuple[Incident, ...], subject: str) -> list[Incident]:
    return [incident for incident in incidents if incident.kind == "part_fault" and incident.subject == subject]


def _run_with_face_fault(path: Path) -> tuple[ScenarioRun, RunSummary, float]:
    with ScenarioRun(path, backend="emulated") as run:
        assert run.tick_until(lambda r: r.sim_time_s >= 0.3, max_ticks=100)
        fault_s = run.sim_time_s
        _emulated(run).nicol.face_board.go_silent()
        summary = run.run(max_ticks=400)
    return run, summary, fault_s


def test_a_face_fault_is_an_incident_at_once_and_an_optional_face_lets_the_run_go_on(tmp_path: Path) -> None:
    run, summary, fault_s = _run_with_face_fault(_write(tmp_path, FACES.format(optional="optional_parts: [face]")))
    assert summary.status == "success", summary.reason
    (found,) = _part_faults(summary.incidents, "face")
    assert 0 <= found.sim_time_s - fault_s <= NOTICED_WITHIN_S
    notes = [event.fields["message"] for event in run.events.of_kind("note")]
    assert any(note.startswith("went on without the face (optional): ") for note in notes), notes


def test_a_face_that_is_not_optional_fails_the_next_expression_but_the_incident_is_at_the_fault(
    tmp_path: Path,
) -> None:
    _, summary, fault_s = _run_with_face_fault(_write(tmp_path, FACES.format(optional="")))
    assert summary.status == "failure" and "face board" in summary.reason, summary.reason
    (found,) = _part_faults(summary.incidents, "face")
    assert 0 <= found.sim_time_s - fault_s <= NOTICED_WITHIN_S  # long before the second expression (1.3 s)


def test_a_head_unplugged_mid_gaze_fails_the_gaze_naming_the_head_and_is_an_incident_at_once(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path, GAZE), backend="emulated") as run:
        assert run.tick_until(lambda r: r.sim_time_s >= 0.1, max_ticks=100)
        fault_s = run.sim_time_s
        _emulated(run).nicol.buses["head"].unplug()
        summary = run.run(max_ticks=400)
    assert summary.status == "failure" and "head: bus" in summary.reason, summary.reason
    (found,) = _part_faults(summary.incidents, "head")
    assert 0 <= found.sim_time_s - fault_s <= NOTICED_WITHIN_S
