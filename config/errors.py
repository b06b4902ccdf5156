"""The project's root exception, the one-line error of a file a user wrote, and an error or a reason on one line:
the bottom of every room."""

from __future__ import annotations


class NicolError(Exception):
    """Root of every error the project raises on purpose (a user's mistake or an expected failure)."""


class ConfigError(NicolError):
    """Configuration that cannot be used: the message names the file, line and field."""

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None, field: str | None = None):
        self.message = message  # without the place, for a caller that names the place itself
        self.source = source
        self.line = line
        self.field = field
        where = ""
        if source is not None:
            where = f"{source}:{line}: " if line is not None else f"{source}: "
        what = f"{field}: " if field else ""
        super().__init__(f"{where}{what}{message}")


CTRL_C_REASON = "stopped by Ctrl-C"  # what a run stopped by Ctrl-C, and the command it ended, say


def one_line(error: BaseException) -> str:
    """An error's message as the one line a summary or a refusal shows: its first line, or its type when it has
    none (Ctrl-C says so)."""
    if isinstance(error, KeyboardInterrupt):
        return CTRL_C_REASON
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def joined_lines(text: str) -> str:
    """A reason or a label on one line: every line kept, joined by single spaces (a log line, a table cell)."""
    return " ".join(str(text).split())
