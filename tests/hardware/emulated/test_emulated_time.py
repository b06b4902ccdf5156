"""The emulators' time moves only when told to, and never back."""

from __future__ import annotations

import pytest

from nicol.hardware.emulated.emulated_time import EmulatedTime


def test_time_moves_only_by_advance() -> None:
    time = EmulatedTime(start_s=2.0)
    assert time.now_s() == 2.0
    time.advance(0.25)
    time.advance(0.0)
    assert time.now_s() == pytest.approx(2.25)


def test_time_never_goes_back() -> None:
    time = EmulatedTime()
    with pytest.raises(ValueError, match="cannot go back"):
        time.advance(-0.1)
    assert time.now_s() == 0.0
