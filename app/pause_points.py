"""Named points of a command where a test can hold the process, to send it a signal exactly there.

`NICOL_TEST_PAUSE_AT=log_created,closing` (comma-separated point names) makes the process, at each of those
points, write `paused at <point>` as a line to its stdout and wait for one byte on its stdin; with the variable
unset (always, outside the tests) a point costs one environment look-up. The points: `imports` (the entry point,
before the command line is imported), `log_created` (the run's output folder and log exist, the header written),
`connecting` (the robot built, about to connect) and `closing` (the run about to stop and disconnect).
"""

from __future__ import annotations

import os

PAUSE_ENV = "NICOL_TEST_PAUSE_AT"


def pause_at(point: str) -> None:
    """Hold here when the test environment names `point`; a signal arriving meanwhile is handled as anywhere."""
    if point not in os.environ.get(PAUSE_ENV, "").split(","):
        return
    os.write(1, f"paused at {point}\n".encode())
    os.read(0, 1)
