"""Numbers in .fap text: whole-number checks and the shortest decimal that reads back exactly."""
from __future__ import annotations

import numpy as np

EXACT_INT = 2 ** 53  # beyond this an int64 is no longer an exact float64


def whole(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """raw as int64, and where it is not a whole number an int64 holds exactly."""
    bad = (raw != np.floor(raw)) | ~(np.abs(raw) < EXACT_INT)
    return np.where(bad, 0, raw).astype(np.int64), bad


def format_numbers(values) -> list[str]:
    """Integers where whole, otherwise the shortest decimal that reads back exactly (repr)."""
    return [str(int(v)) if v.is_integer() else repr(v) for v in map(float, values)]


def format_number(value: float) -> str:
    """One number as `format_numbers` writes it."""
    return format_numbers([value])[0]


def json_number(v: float) -> int | float:
    """A number for JSON: an int where it is a whole number an int64 holds exactly."""
    return int(v) if float(v).is_integer() and abs(v) < EXACT_INT else float(v)
