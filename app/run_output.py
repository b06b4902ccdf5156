"""A run's output folder (its speech WAVs): a fresh one of its own, or one asked for that holds no earlier run's."""

from __future__ import annotations

import contextlib
import itertools
import re
from datetime import UTC, datetime
from pathlib import Path

from nicol.config.errors import ConfigError

RUN_OUTPUT_FILES = "*.wav"  # what a run leaves in its output folder: one WAV per utterance


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "scenario"


def fresh_output_dir(root: Path, scenario: str, started_utc: datetime) -> Path:
    """A folder of the run's own under `root`: `<scenario>-<UTC time>`, `-2`, `-3`... created exclusively."""
    base = f"{_slug(scenario)}-{started_utc.astimezone(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    try:
        root.mkdir(parents=True, exist_ok=True)
        for number in itertools.count(1):
            folder = root / (base if number == 1 else f"{base}-{number}")
            try:
                folder.mkdir()
            except FileExistsError:
                continue
            return folder
    except OSError as error:
        raise ConfigError(
            f"cannot make the run's output folder: {error.strerror or error}", source=str(root), field="--out-dir"
        ) from None
    raise AssertionError("unreachable")  # pragma: no cover


def remove_if_empty(folder: Path) -> None:
    """Remove `folder` if nothing is in it (a fresh run folder its run never wrote in); a folder holding anything,
    or one that is gone already, stays as it is."""
    with contextlib.suppress(OSError):
        folder.rmdir()  # refused by the system for a folder that holds anything


def claim_output_dir(folder: Path, *, overwrite: bool) -> Path:
    """An explicit output folder: refused when it holds an earlier run's files, unless `overwrite` removes them."""
    try:
        if folder.exists() and not folder.is_dir():
            raise ConfigError("is a file, not a folder", source=str(folder), field="--out-dir")
        earlier = sorted(folder.glob(RUN_OUTPUT_FILES)) if folder.is_dir() else []
        if earlier and not overwrite:
            raise ConfigError(
                f"already holds an earlier run's files ({earlier[0].name}, ...); leave --out-dir out for a fresh "
                "folder, choose another, or pass --overwrite to replace them",
                source=str(folder),
                field="--out-dir",
            )
        for path in earlier:
            path.unlink()
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(
            f"cannot use the output folder: {error.strerror or error}", source=str(folder), field="--out-dir"
        ) from None
    return folder
