"""Set-up every room's tests share."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import nicol.hardware

# Runs `program` (Python source; argv[1] is `path`) in a fresh interpreter that may map at most `limit_bytes` of
# address space, importing this tree's `nicol`: a file crafted to exhaust memory must fail there with one line.
MemoryLimitedRun = Callable[[str, Path, int], "subprocess.CompletedProcess[str]"]


@pytest.fixture
def run_within_memory() -> MemoryLimitedRun:
    import_root = Path(nicol.hardware.__file__).parents[2]  # the folder that holds this `nicol`

    def run(program: str, path: Path, limit_bytes: int) -> subprocess.CompletedProcess[str]:
        def limit_memory() -> None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

        return subprocess.run(
            [sys.executable, "-c", program, str(path)],
            env={**os.environ, "PYTHONPATH": str(import_root)},
            capture_output=True,
            text=True,
            timeout=60,
            preexec_fn=limit_memory,
            check=False,
        )

    return run
