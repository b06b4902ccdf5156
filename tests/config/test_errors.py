"""An error or a reason on one line: the first line of an error, or every line of a reason joined."""

from __future__ import annotations

from nicol.config.errors import joined_lines, one_line


def test_an_error_is_its_first_line_or_its_type() -> None:
    assert one_line(ValueError("\n  cannot open the bus  \n(second line)")) == "cannot open the bus"
    assert one_line(RuntimeError()) == "RuntimeError"
    assert one_line(KeyboardInterrupt()) == "stopped by Ctrl-C"


def test_a_reason_keeps_every_line_joined() -> None:
    assert joined_lines("out of reach:\n  joint 3\tat its limit ") == "out of reach: joint 3 at its limit"
