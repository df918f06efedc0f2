"""The text of p-values (the page, the CLI and the JSON share it)."""

from __future__ import annotations

import math
from typing import Any

_P_KEYS = ("p", "p_holm", "p_one_sided", "p_independent")


def format_p(p: float | None, *, floor: float | None = None) -> str:
    """Return p as text: "—" if undefined, "< 0.001" below 0.001, "≤ floor" at a resampling
    floor, else three decimals."""
    if p is None or not math.isfinite(p):
        return "—"
    if floor is not None and p <= floor * (1 + 1e-9):
        return "< 0.001" if floor < 0.001 else f"≤ {math.ceil(floor * 1000) / 1000:.3f}"
    if p < 0.001:
        return "< 0.001"
    return f"{p:.3f}"


def add_p_texts(data: Any) -> Any:
    """Add `<key>_text` (format_p) beside every p-value key of the nested dicts; return data."""
    if isinstance(data, dict):
        for key in _P_KEYS:
            if key in data and (data[key] is None or isinstance(data[key], float | int)):
                floor = data.get("p_floor") if key == "p" else None
                data[f"{key}_text"] = format_p(data[key], floor=floor)
        for value in list(data.values()):
            add_p_texts(value)
    elif isinstance(data, list):
        for value in data:
            add_p_texts(value)
    return data
