"""Bounded reads: a regular file within its limit is read; anything else is refused before a byte is read."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import pytest

from nicol.config.errors import ConfigError
from nicol.config.files import (
    FileRefusedError,
    NotTextError,
    format_size,
    open_regular_file,
    read_bounded_bytes,
    read_bounded_text,
)


def test_a_regular_file_within_its_limit_is_read_whole(tmp_path: Path) -> None:
    path = tmp_path / "small.txt"
    path.write_bytes(b"twelve bytes")
    assert read_bounded_bytes(path, 12) == b"twelve bytes"
    assert read_bounded_text(path, 100) == "twelve bytes"
    with open_regular_file(path, 12) as stream:
        assert stream.read() == b"twelve bytes"


def test_a_file_one_byte_over_its_limit_is_refused_naming_the_limit(tmp_path: Path) -> None:
    path = tmp_path / "big.bin"
    path.write_bytes(b"x" * 2049)
    with pytest.raises(FileRefusedError) as caught:
        read_bounded_bytes(path, 2048, what="a test file")
    assert str(caught.value) == f"{path}: 2 KiB is larger than the 2 KiB limit for a test file"
    assert isinstance(caught.value, ConfigError) and caught.value.source == str(path)


@pytest.mark.parametrize(
    ("make", "kind"),
    [
        (lambda folder: Path("/dev/zero"), "is a character device"),
        (lambda folder: folder, "is a folder"),
        (lambda folder: folder / "absent.txt", "no such file"),
        (lambda folder: folder / "absent" / "deeper.txt", "no such file"),
    ],
    ids=["device", "folder", "missing", "missing-folder"],
)
def test_what_is_not_a_regular_file_is_refused(tmp_path: Path, make: object, kind: str) -> None:
    path = make(tmp_path)  # type: ignore[operator]
    with pytest.raises(FileRefusedError, match=kind):
        read_bounded_bytes(path, 1024)


def test_a_named_pipe_is_refused_without_waiting_for_a_writer(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    started = time.perf_counter()
    with pytest.raises(FileRefusedError, match="is a named pipe"):
        read_bounded_text(fifo, 1024)
    assert time.perf_counter() - started < 1.0


def test_a_socket_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.sock"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind(str(path))
        with pytest.raises(FileRefusedError, match="is a socket"):
            read_bounded_bytes(path, 1024)
    finally:
        server.close()


def test_a_file_that_cannot_be_opened_says_why(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "locked.txt"
    path.write_text("x")

    def refused(*args: object) -> int:  # what open(2) answers for a file without read permission (root reads all)
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(os, "open", refused)
    with pytest.raises(FileRefusedError, match="cannot be read: Permission denied"):
        read_bounded_bytes(path, 1024)


def test_a_symbolic_link_to_a_regular_file_is_read(tmp_path: Path) -> None:
    (tmp_path / "real.txt").write_text("hello")
    (tmp_path / "link.txt").symlink_to(tmp_path / "real.txt")
    assert read_bounded_text(tmp_path / "link.txt", 10) == "hello"
    (tmp_path / "to-zero").symlink_to("/dev/zero")
    with pytest.raises(FileRefusedError, match="character device"):
        read_bounded_text(tmp_path / "to-zero", 10)


def test_bytes_that_are_not_utf8_name_offset_line_and_column_not_the_text(tmp_path: Path) -> None:
    path = tmp_path / "latin1.txt"
    path.write_bytes("first line\nsecret café\n".encode("latin-1"))
    with pytest.raises(NotTextError) as caught:
        read_bounded_text(path, 1024, source_name="latin1.txt")
    error = caught.value
    assert (error.offset, error.line, error.column) == (21, 2, 11)
    assert str(error) == "latin1.txt:2: not UTF-8 text: byte 0xe9 at offset 21, column 11"


def test_sizes_read_as_a_person_says_them() -> None:
    assert [format_size(n) for n in (512, 1536, 1 << 20, 64 << 20)] == ["512 bytes", "1.5 KiB", "1 MiB", "64 MiB"]
