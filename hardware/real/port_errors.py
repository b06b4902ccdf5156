"""The operating system's words for a serial port failure, for the messages that name the port."""

from __future__ import annotations

import termios


def port_failure_reason(error: BaseException) -> str:
    """What went wrong, without pyserial's wrapping (which repeats the port); termios gives (errno, text)."""
    for candidate in (error.__context__, error):
        if isinstance(candidate, OSError) and candidate.strerror:
            return str(candidate.strerror)
    if isinstance(error, termios.error) and len(error.args) == 2:
        return str(error.args[1])
    return str(error) or type(error).__name__
