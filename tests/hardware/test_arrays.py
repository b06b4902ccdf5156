"""`jsonable`: the one turning of values that may hold arrays into plain JSON, whole for the log, cut for a page."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from nicol.hardware.arrays import jsonable


def test_the_log_keeps_every_value_whole() -> None:
    value = {"at": np.array([0.123456789, 1.0]), 3: (1, "a"), "path": Path("x/y"), "n": np.float64(2.5), "f": None}
    plain = jsonable(value)
    assert plain == {"at": [0.123456789, 1.0], "3": [1, "a"], "path": "x/y", "n": 2.5, "f": None}
    assert json.loads(json.dumps(plain)) == plain


def test_a_page_gets_values_cut() -> None:
    value = {"xs": list(range(100)), "at": np.array([0.123456789]), "thing": Path("p" * 300)}
    plain = jsonable(value, float_digits=4, max_items=50, max_text_chars=200)
    assert plain["xs"] == list(range(50)) and plain["at"] == [0.1235]
    assert len(plain["thing"]) == 200 and plain["thing"].endswith("...")
