"""What every part of the study analysis shares: the settings, array types and JSON values."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

CONFIDENCE = 0.95
KINDS: tuple[str, ...] = ("pearson", "spearman", "kendall")
DEFAULT_COMPARE: tuple[str, str] = ("srgr", "l1div")
# Correlation p-values are exact permutation p-values up to this n (9! = 362,880 orderings).
EXACT_MAX_N = 9
# Cells of one batch of the O(b·n²) Kendall kernel (float32): bounds its memory to ~16 MiB.
_KENDALL_BATCH_CELLS = 1 << 22

Seed = int | np.random.SeedSequence | None
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


def _native(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def _f(value: Any) -> float | None:
    """A finite float, or None (NaN/inf are not JSON)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _ci(lo: Any, hi: Any) -> list[float] | None:
    lo, hi = _f(lo), _f(hi)
    return None if lo is None or hi is None else [lo, hi]


def _key(label: Any) -> str:
    return label if isinstance(label, str) else str(label)
