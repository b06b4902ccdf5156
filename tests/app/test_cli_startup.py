"""The command line starts without the heavy libraries that only some commands need."""

from __future__ import annotations

import subprocess
import sys


def test_starting_the_cli_does_not_import_torch() -> None:
    """torch costs seconds and hundreds of MB; only the learned vision pipelines need it, so it loads with them."""
    probe = "import sys, nicol.app.cli; print('torch' in sys.modules)"
    completed = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert completed.stdout.strip().splitlines()[-1] == "False"
