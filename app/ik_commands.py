"""`nicol-app ik solve`: a batch of targets from JSON lines.

Input lines: {"id": ..., "arm": "right"|"left", "position": [x, y, z], "orientation": [qx, qy, qz, qw]}, the world
pose of r_tool0 / l_tool0 ("orientation" may be left out for a position-only goal); "id" a string or an integer.
Output lines: {"id": ..., "joints": [8 values] or null, "reached": true|false, "time_s": ..., "position_error_m": ...,
"orientation_error_deg": ...}, and "out_of_reach": why, for a target beyond the arm's reach (answered at once, without
a search; its position error is the least any pose of the arm has). Every solve stops at TRAC-IK's tolerance (1e-5 m,
1e-5 rad) unless `--tolerance` says otherwise; `--closest` answers the nearest pose found when none meets it.

A bad line (bad JSON, a missing or wrong field, a target under the table, not UTF-8, longer than `MAX_LINE_BYTES`,
nested deeper than `MAX_NESTING`) is reported as file:line: what is wrong, without echoing the line, and skipped;
the rest run, and the exit code is then 1; when no line is left to solve, the first bad one is the one-line error,
exit code 2. A targets file that is not a regular file (a device such as /dev/zero, a pipe, a directory) or is
larger than `MAX_TARGETS_FILE_BYTES` is refused with one line, exit code 2.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, BinaryIO

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from nicol.config.errors import ConfigError
from nicol.config.files import open_regular_file
from nicol.hardware.model.parts import SIDES, Side
from nicol.skills.ik.base import IKError, IKResult, IKTarget, check_solver, parse_tolerance, tolerance_text
from nicol.skills.ik.batch import CLOSEST_SOLVERS, BatchJob, BatchSolver
from nicol.skills.ik.chain import ArmChain, check_target
from nicol.skills.ik.gaikpy import PAPER_NAME as GAIKPY_PAPER
from nicol.skills.ik.gaikpy_fast import NAME as GAIKPY

ik_app = typer.Typer(no_args_is_help=True, add_completion=False, help="Inverse kinematics for NICOL's arms.")
_stdout = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False)

EXIT_SKIPPED_LINES = 1
CONFIGS = ("fast", "paper")


# Bounds on a targets file: a line longer than this, or a file larger, is refused without being parsed or echoed.
MAX_LINE_BYTES = 4096
MAX_TARGETS_FILE_BYTES = 16 * 1024 * 1024  # about 100,000 targets
MAX_REPORTED_ERRORS = 100  # bad lines shown one by one; the rest are counted
MAX_NESTING = 8  # a target needs 2 levels; deeper is refused before json (whose parser recurses) sees it
MAX_ID_CHARS = 200
MAX_ID_INTEGER = 2**63
_JSON_STRING_OR_BRACKET = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


@dataclass(frozen=True)
class TargetLine:
    line: int
    id: Any
    target: IKTarget


def _brief(value: object) -> str:
    """A value for an error message, cut short so a hostile line is not echoed."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= MAX_ID_INTEGER:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value) if not isinstance(value, list | dict) else f"a JSON {type(value).__name__}"
    return text if len(text) <= 40 else text[:37] + "..."


def nesting_depth(text: str) -> int:
    """Deepest bracket nesting of a JSON text, brackets inside strings not counted; no recursion."""
    depth = deepest = 0
    for match in _JSON_STRING_OR_BRACKET.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest


def _numbers(value: object, count: int, field: str, where: str, line: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise ConfigError(f"must be a list of {count} numbers", source=where, line=line, field=field)
    numbers = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float):
            raise ConfigError(f"must be a list of {count} finite numbers", source=where, line=line, field=field)
        try:
            number = float(item)
        except OverflowError:  # an integer too large for a float
            number = math.inf
        if not math.isfinite(number):
            raise ConfigError(f"must be a list of {count} finite numbers", source=where, line=line, field=field)
        numbers.append(number)
    return tuple(numbers)


def _target_id(record: dict[str, Any], where: str, line: int) -> str | int:
    if "id" not in record:
        raise ConfigError("missing", source=where, line=line, field="id")
    value = record["id"]
    if isinstance(value, str) and len(value) <= MAX_ID_CHARS:
        return value
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) < MAX_ID_INTEGER:
        return value
    raise ConfigError(
        f"must be a string of at most {MAX_ID_CHARS} characters or an integer below 2**63, got {_brief(value)}",
        source=where,
        line=line,
        field="id",
    )


def parse_target_line(text: str, where: str, line: int, chains: dict[Side, ArmChain]) -> TargetLine:
    """One input line as a checked target; raises ConfigError naming the file, line and field."""
    if nesting_depth(text) > MAX_NESTING:
        raise ConfigError(f"nested deeper than {MAX_NESTING} levels", source=where, line=line)
    try:
        record = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"not JSON ({error.msg}, column {error.colno})", source=where, line=line) from None
    except (ValueError, RecursionError):  # a number past Python's digit limit, say
        raise ConfigError("not JSON this program accepts (a number too long?)", source=where, line=line) from None
    if not isinstance(record, dict):
        raise ConfigError("must be a JSON object", source=where, line=line)
    unknown = sorted(set(record) - {"id", "arm", "position", "orientation"})
    if unknown:
        names = ", ".join(_brief(name) for name in unknown[:5])
        raise ConfigError(f"unknown field(s) {names}", source=where, line=line)
    target_id = _target_id(record, where, line)
    arm = record.get("arm")
    if not isinstance(arm, str) or arm not in SIDES:
        raise ConfigError(f"must be 'right' or 'left', got {_brief(arm)}", source=where, line=line, field="arm")
    side: Side = "right" if arm == "right" else "left"
    if "position" not in record:
        raise ConfigError("missing", source=where, line=line, field="position")
    position = _numbers(record["position"], 3, "position", where, line)
    orientation = None
    if record.get("orientation") is not None:
        orientation = _numbers(record["orientation"], 4, "orientation", where, line)
    quaternion = None if orientation is None else (orientation[0], orientation[1], orientation[2], orientation[3])
    target = IKTarget(side, (position[0], position[1], position[2]), quaternion)
    try:
        check_target(chains[side], target)
    except IKError as error:
        raise ConfigError(str(error), source=where, line=line) from None
    return TargetLine(line, target_id, target)


def _raw_lines(path: Path, stream: BinaryIO) -> Iterator[bytes | int]:
    """Each line's bytes, or the length of a line over `MAX_LINE_BYTES` (read past, never held); stops at the
    size limit, so a file that grows while it is read is still bounded."""
    total = 0
    while True:
        raw = stream.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        total += len(raw)
        if len(raw) > MAX_LINE_BYTES and not raw.endswith(b"\n"):
            length = len(raw)
            while raw and not raw.endswith(b"\n") and total <= MAX_TARGETS_FILE_BYTES:
                raw = stream.readline(MAX_LINE_BYTES + 1)
                length += len(raw)
                total += len(raw)
            yield length
        else:
            yield raw.rstrip(b"\n").rstrip(b"\r")
        if total > MAX_TARGETS_FILE_BYTES:
            raise ConfigError(f"grew over the limit of {MAX_TARGETS_FILE_BYTES} bytes while read", source=str(path))


def _decoded_line(raw: bytes | int, where: str, line: int) -> str:
    if isinstance(raw, int):
        raise ConfigError(f"{raw} bytes long, longer than the limit of {MAX_LINE_BYTES}", source=where, line=line)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"not UTF-8 (byte 0x{raw[error.start]:02x} at column {error.start + 1})", source=where, line=line
        ) from None


@dataclass(frozen=True)
class TargetsFile:
    """The good lines of a targets file, the first `MAX_REPORTED_ERRORS` bad ones, and how many were bad."""

    targets: list[TargetLine]
    errors: list[ConfigError]
    bad_lines: int


def read_targets(path: Path) -> TargetsFile:
    """Every good line of a targets file, and the errors of the bad ones (blank lines are skipped silently)."""
    chains: dict[Side, ArmChain] = {side: ArmChain(side) for side in SIDES}
    targets: list[TargetLine] = []
    errors: list[ConfigError] = []
    bad_lines = 0
    try:
        with open_regular_file(path, MAX_TARGETS_FILE_BYTES, what="a targets file") as stream:
            for number, raw in enumerate(_raw_lines(path, stream), start=1):
                try:
                    text = _decoded_line(raw, str(path), number)
                    if text.strip():
                        targets.append(parse_target_line(text, str(path), number, chains))
                except ConfigError as error:
                    bad_lines += 1
                    if len(errors) < MAX_REPORTED_ERRORS:
                        errors.append(error)
    except OSError as error:
        raise ConfigError(f"cannot read targets: {error.strerror}", source=str(path)) from None
    return TargetsFile(targets, errors, bad_lines)


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def answer_record(target_id: Any, result: IKResult) -> dict[str, Any]:
    record = {
        "id": target_id,
        "joints": None if result.joints_rad is None else [float(value) for value in result.joints_rad],
        "reached": result.reached,
        "time_s": result.time_s,
        "position_error_m": _finite_or_none(result.position_error_m),
        "orientation_error_deg": _finite_or_none(result.orientation_error_deg),
    }
    if result.out_of_reach is not None:
        record["out_of_reach"] = result.out_of_reach
    return record


def progress_bar() -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=_stderr,
        transient=True,
    )


def _solver_for(solver: str, config: str) -> str:
    if config not in CONFIGS:
        raise ConfigError(f"must be one of {', '.join(CONFIGS)}, got {config[:40]!r}", field="--config")
    if config == "paper":
        if solver not in (GAIKPY, GAIKPY_PAPER):
            raise ConfigError("--config paper is GAIKPy's; leave --solver at gaikpy", field="--config")
        return GAIKPY_PAPER
    check_solver(solver)
    return solver


def nothing_to_solve(errors: list[ConfigError], bad_lines: int) -> ConfigError:
    """The one-line error of a targets file with no line to solve: its first bad line, and that all are bad."""
    first = min(errors, key=lambda error: error.line or 0)
    lines = f"{bad_lines} line{'s' if bad_lines != 1 else ''}"
    return ConfigError(
        f"{first.message}; nothing to solve: every line of the file is bad ({lines})",
        source=first.source,
        line=first.line,
        field=first.field,
    )


@ik_app.command("solve")
def solve(
    targets: Annotated[Path, typer.Option("--targets", help="JSON lines of targets")],
    out: Annotated[Path, typer.Option("--out", help="JSON lines of answers to write")],
    solver: Annotated[str, typer.Option("--solver", help="IK solver name")] = GAIKPY,
    config: Annotated[str, typer.Option("--config", help="gaikpy: fast (default) or paper (the paper's GAIKPy)")] = (
        "fast"
    ),
    tolerance: Annotated[
        str, typer.Option("--tolerance", help="strict (1e-5 m, 1e-5 rad), paper (10 mm, 20 deg) or MM,DEG")
    ] = "strict",
    budget_s: Annotated[float, typer.Option("--budget-s", min=0.001, help="time per target [s]")] = 1.0,
    seed: Annotated[int, typer.Option("--seed", help="random seed: same seed, same answers")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="processes solving targets side by side")] = 1,
    closest: Annotated[
        bool, typer.Option("--closest", help="gaikpy: answer the nearest pose when none meets the tolerance")
    ] = False,
) -> None:
    """Solve every target of a file; answers keep the input order and are the same for any --workers."""
    name = _solver_for(solver, config)
    wanted = parse_tolerance(tolerance)
    if closest and name not in CLOSEST_SOLVERS:
        raise ConfigError(f"only {' and '.join(CLOSEST_SOLVERS)} answer the closest pose", field="--closest")
    job = BatchJob(name, wanted, budget_s, seed, closest)
    read = read_targets(targets)
    good, bad, bad_lines = read.targets, read.errors, read.bad_lines
    if not good and bad:
        raise nothing_to_solve(bad, bad_lines)
    for error in bad:
        _stderr.print(f"[yellow]skipped[/] {escape(str(error))}", soft_wrap=True)
    if bad_lines > len(bad):
        _stderr.print(f"[yellow]skipped[/] {bad_lines - len(bad)} more bad line(s) of {targets}", soft_wrap=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    reached = solved = 0
    started = time.perf_counter()
    batch = BatchSolver(job, max(1, min(workers, len(good))))
    with batch, out.open("w", encoding="utf-8") as sink, progress_bar() as progress:  # workers start before the bar
        task = progress.add_task(name, total=len(good))
        for answer in batch.solve([item.target for item in good]):
            item = good[answer.index]
            progress.advance(task)
            if answer.result is None:  # a target this solver cannot take (trac-ik: no orientation)
                bad_lines += 1
                refused = ConfigError(answer.refused or "refused", source=str(targets), line=item.line)
                bad.append(refused)
                _stderr.print(f"[yellow]skipped[/] {escape(str(refused))}", soft_wrap=True)
                continue
            solved += 1
            reached += answer.result.reached
            sink.write(json.dumps(answer_record(item.id, answer.result)) + "\n")
    if not solved and bad:
        raise nothing_to_solve(bad, bad_lines)
    elapsed = time.perf_counter() - started
    rate = solved / elapsed if elapsed > 0 else 0.0
    _stdout.print(
        f"{name}: {reached}/{solved} reached ({tolerance_text(wanted)}) in {elapsed:.2f} s, {rate:.1f} targets/s "
        f"on {workers} worker(s); wrote {out}",
        soft_wrap=True,
    )
    if bad_lines:
        _stdout.print(f"{bad_lines} bad line(s) skipped")
        raise typer.Exit(EXIT_SKIPPED_LINES)
