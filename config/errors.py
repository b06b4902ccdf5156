"""The project's root exception and the one-line error of a file a user wrote: the bottom of every room."""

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
