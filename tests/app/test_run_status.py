"""The run statuses: one list, spelled in the log as before, and each run's exit status from it."""

from __future__ import annotations

import json

from nicol.app.run_status import EXIT_CTRL_C, TREE_OUTCOMES, RunStatus
from nicol.app.run_summary import Incident, RunSummary
from nicol.hardware.interfaces import RobotEvent


def test_the_statuses_are_the_strings_the_logs_hold() -> None:
    assert [str(status) for status in RunStatus] == [
        "running",
        "success",
        "failure",
        "timeout",
        "stopped",
        "estop",
        "log_failed",
        "error",
        "setup_failed",
    ]
    assert json.dumps([RunStatus.ESTOP]) == '["estop"]' and RunStatus("timeout") == "timeout"
    assert {str(status) for status in TREE_OUTCOMES} == {"success", "failure", "timeout"}


def test_exit_codes() -> None:
    codes = {status: RunSummary("s", status, "", 0, 0.0, 0.0).exit_code for status in RunStatus}
    assert codes[RunStatus.SUCCESS] == 0 and codes[RunStatus.SETUP_FAILED] == 2
    assert {code for status, code in codes.items() if status not in (RunStatus.SUCCESS, RunStatus.SETUP_FAILED)} == {1}


def test_a_stop_by_ctrl_c_exits_130_as_the_shell_has_it_and_other_stops_1() -> None:
    by_ctrl_c = RunSummary("s", RunStatus.STOPPED, "stopped by Ctrl-C", 0, 0.0, 0.0)
    by_sigterm = RunSummary("s", RunStatus.STOPPED, "stopped by SIGTERM", 0, 0.0, 0.0)
    assert (by_ctrl_c.exit_code, by_sigterm.exit_code) == (EXIT_CTRL_C, 1) and EXIT_CTRL_C == 130


def test_an_incident_is_a_robot_event_and_the_summary_spells_its_time_sim_time_s() -> None:
    incident = Incident(1.25, "off_table", "mug", "fell")
    assert isinstance(incident, RobotEvent) and incident.sim_time_s == 1.25
    summary = RunSummary("s", RunStatus.FAILURE, "r", 3, 1.5, 2.0, incidents=(incident,))
    written = json.loads(json.dumps(summary.as_dict()))
    assert written["status"] == "failure"
    assert written["incidents"] == [{"sim_time_s": 1.25, "kind": "off_table", "subject": "mug", "detail": "fell"}]
