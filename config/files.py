"""Reading a file a user names, bounded: a regular file no larger than its limit, or a one-line error.

A path on a command line can name anything: a folder, `/dev/zero` (endless), a named pipe (an `open()` that waits
for a writer forever), a socket, or a regular file far larger than any scenario. Every file the app reads from a
user goes through here, so that none of those can hang it or fill its memory:

- the kind is checked with `os.stat` before opening, and again with `os.fstat` on the opened descriptor (the path
  may have been swapped in between); anything but a regular file is refused;
- the descriptor is opened with `O_NONBLOCK`, so a pipe put in place of the file cannot block the open;
- the size is checked against the caller's limit before reading, and the read itself asks for at most one byte
  more than the limit, so a file that grows while it is read is refused too.

Errors are `FileRefusedError` (a `ConfigError`, so the CLI ends with exit 2 and one line); they name the file and
never quote what is in it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

from nicol.config.errors import ConfigError

BYTES_PER_KIB = 1024
BYTES_PER_MIB = 1024 * 1024

_OPEN_FLAGS = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC  # a swapped-in tty never becomes ours
_NOT_REGULAR = (
    (stat.S_ISDIR, "is a folder, not a file"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISFIFO, "is a named pipe, not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


class FileRefusedError(ConfigError):
    """A file that is not read: missing, unreadable, not a regular file, or larger than its limit."""


class NotTextError(FileRefusedError):
    """A file that is not UTF-8 text; `offset` is the first bad byte's, `line` and `column` (1-based) where it is."""

    def __init__(self, source: str, offset: int, line: int, column: int, byte: int) -> None:
        self.offset = offset
        self.column = column
        self.problem = f"not UTF-8 text: byte 0x{byte:02x} at offset {offset}"
        super().__init__(f"{self.problem}, column {column}", source=source, line=line)


def format_size(size_bytes: int) -> str:
    """`1048576` -> `1 MiB`, `1536` -> `1.5 KiB`: a limit as a person reads it."""
    for unit, scale in (("MiB", BYTES_PER_MIB), ("KiB", BYTES_PER_KIB)):
        if size_bytes >= scale:
            return f"{size_bytes / scale:.3g} {unit}"
    return f"{size_bytes} bytes"


def _refuse_unless_regular(mode: int, source: str) -> None:
    for test, message in _NOT_REGULAR:
        if test(mode):
            raise FileRefusedError(message, source=source)
    if not stat.S_ISREG(mode):
        raise FileRefusedError("is not a regular file", source=source)


def _refuse_if_larger(size_bytes: int, max_bytes: int, what: str, source: str) -> None:
    if size_bytes > max_bytes:
        raise FileRefusedError(
            f"{format_size(size_bytes)} is larger than the {format_size(max_bytes)} limit for {what}", source=source
        )


def _unreadable(error: OSError, source: str) -> FileRefusedError:
    if isinstance(error, FileNotFoundError | NotADirectoryError):
        return FileRefusedError("no such file", source=source)
    if isinstance(error, IsADirectoryError):
        return FileRefusedError("is a folder, not a file", source=source)
    return FileRefusedError(f"cannot be read: {error.strerror or error}", source=source)


def open_regular_file(path: Path, max_bytes: int, *, what: str = "a file", source_name: str | None = None) -> BinaryIO:
    """Open `path` for reading once it is known to be a regular file of at most `max_bytes`; the caller closes it.

    `what` names the kind of file in the size message ("a YAML file", "a picture").
    """
    source = source_name or str(path)
    try:
        _refuse_unless_regular(os.stat(path).st_mode, source)
        descriptor = os.open(path, _OPEN_FLAGS)
    except OSError as error:
        raise _unreadable(error, source) from None
    try:
        opened = os.fstat(descriptor)
        _refuse_unless_regular(opened.st_mode, source)
        _refuse_if_larger(opened.st_size, max_bytes, what, source)
        os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb")
    except BaseException:
        os.close(descriptor)
        raise


def read_bounded_bytes(path: Path, max_bytes: int, *, what: str = "a file", source_name: str | None = None) -> bytes:
    """The whole of a regular file of at most `max_bytes`; FileRefusedError otherwise, before anything is read."""
    source = source_name or str(path)
    try:
        with open_regular_file(path, max_bytes, what=what, source_name=source) as stream:
            data = stream.read(max_bytes + 1)
    except OSError as error:
        raise _unreadable(error, source) from None
    _refuse_if_larger(len(data), max_bytes, what, source)  # it grew after the size was checked
    return data


def decode_utf8(data: bytes, source: str) -> str:
    """UTF-8 text, or NotTextError naming the first bad byte's offset, line and column (never the text itself)."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line_start = data.rfind(b"\n", 0, error.start) + 1
        line = data.count(b"\n", 0, error.start) + 1
        raise NotTextError(source, error.start, line, error.start - line_start + 1, data[error.start]) from None


def read_bounded_text(path: Path, max_bytes: int, *, what: str = "a file", source_name: str | None = None) -> str:
    """A UTF-8 text file of at most `max_bytes`, bounded as `read_bounded_bytes`."""
    source = source_name or str(path)
    return decode_utf8(read_bounded_bytes(path, max_bytes, what=what, source_name=source), source)
