"""The array types every room's annotations use, in one place (numpy's typing spelled once), and the one turning of
values that may hold arrays into plain JSON."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
UInt8Array = npt.NDArray[np.uint8]


def jsonable(
    value: Any, *, float_digits: int | None = None, max_items: int | None = None, max_text_chars: int | None = None
) -> Any:
    """`value` as plain JSON values: arrays (anything with `tolist`) and tuples become lists, keys become text,
    anything else not JSON becomes its text. The study log keeps every value whole (the defaults); the console cuts
    for a page: floats rounded to `float_digits` (one that is not finite as its text, which strict JSON needs),
    lists to their first `max_items`, such texts to `max_text_chars`.
    """

    def plain(item: Any) -> Any:
        if isinstance(item, dict):
            return {str(key): plain(inner) for key, inner in item.items()}
        if isinstance(item, list | tuple):
            return [plain(inner) for inner in item[:max_items]]
        if hasattr(item, "tolist"):
            return plain(item.tolist())
        if isinstance(item, float):
            if float_digits is None:
                return item
            return round(item, float_digits) if math.isfinite(item) else str(item)
        if isinstance(item, str | int | bool) or item is None:
            return item
        text = str(item)
        if max_text_chars is None or len(text) <= max_text_chars:
            return text
        return text[: max_text_chars - 3] + "..."

    return plain(value)
