"""The drivers' argument checks: one wording for a value that must be positive, or not negative."""

from __future__ import annotations

import pytest

from nicol.hardware.errors import require_non_negative, require_positive


def test_a_value_that_must_be_positive() -> None:
    require_positive("reply_timeout_s", 0.1)
    with pytest.raises(ValueError, match=r"^reply_timeout_s must be > 0, got 0$"):
        require_positive("reply_timeout_s", 0)


def test_a_value_that_must_not_be_negative() -> None:
    require_non_negative("retries", 0)
    with pytest.raises(ValueError, match=r"^retries must be >= 0, got -1$"):
        require_non_negative("retries", -1)
