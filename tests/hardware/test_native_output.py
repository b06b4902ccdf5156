"""Native libraries that print as they load stay silent, whichever module imports them first."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import nicol.hardware

IMPORT_ROOT = Path(nicol.hardware.__file__).parents[2]  # the folder that holds this `nicol`


def _output_of(program: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", program],
        env={**os.environ, "PYTHONPATH": str(IMPORT_ROOT)},
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return done.stdout + done.stderr


def test_pybullet_announces_its_build_time_unless_imported_quietly() -> None:
    assert "build time" in _output_of("import pybullet")
    assert _output_of("from nicol.hardware.native_output import import_quietly; import_quietly('pybullet')") == ""


def test_the_pybullet_solver_imported_first_prints_nothing() -> None:
    assert _output_of("import nicol.skills.ik.pybullet_ik") == ""
