"""How a run ended (or that it still runs): the one list of run statuses, as the summary, the study log and the
study's trial states spell them."""

from __future__ import annotations

from enum import StrEnum

from nicol.config.errors import CTRL_C_REASON

EXIT_CTRL_C = 130  # a command ended by Ctrl-C: the shell's own code for it (128 + SIGINT)


class RunStatus(StrEnum):
    """A run's status; the log holds the value (`"success"`, ...), and each compares equal to its text."""

    RUNNING = "running"  # not ended yet (a summary taken mid-run)
    SUCCESS = "success"  # the tree's root succeeded
    FAILURE = "failure"  # the tree's root failed (the summary names the node to blame)
    TIMEOUT = "timeout"  # still running at the scenario's max_sim_time_s
    STOPPED = "stopped"  # Ctrl-C, SIGTERM, SIGHUP or the operator's stop
    ESTOP = "estop"  # the e-stop engaged
    LOG_FAILED = "log_failed"  # the study log could not be written
    ERROR = "error"  # an unexpected error ended it
    SETUP_FAILED = "setup_failed"  # it never ticked: connecting or setting the tree up failed

    @property
    def exit_code(self) -> int:
        """The command's exit status for a run that ended so: 0 success, 2 a set-up that failed, 1 otherwise
        (`run_exit_code`: 130 for a stop by Ctrl-C)."""
        if self is RunStatus.SETUP_FAILED:
            return 2
        return 0 if self is RunStatus.SUCCESS else 1


def run_exit_code(status: RunStatus, reason: str) -> int:
    """The command's exit status for a run that ended with `status` for `reason`: `EXIT_CTRL_C` when Ctrl-C stopped
    it (in the set-up or while it ticked), else the status's own."""
    if status is RunStatus.STOPPED and reason == CTRL_C_REASON:
        return EXIT_CTRL_C
    return status.exit_code


# The tree's own outcomes: a study trial that ended so is done; any other end sets the attempt aside.
TREE_OUTCOMES = frozenset({RunStatus.SUCCESS, RunStatus.FAILURE, RunStatus.TIMEOUT})
