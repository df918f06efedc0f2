"""Exclusions: participants failing attention checks, merged with the caller's own exclusions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from core_model.stats.study_analysis.base import _native
from core_model.stats.study_analysis.inputs import _encode


def attention_exclusions(
    participant: npt.ArrayLike, passed: npt.ArrayLike, *, max_failures: int = 2
) -> list[dict[str, Any]]:
    """Return the participants with at least max_failures failed attention checks."""
    if max_failures < 1:
        raise ValueError(f"max_failures must be at least 1, got {max_failures}")
    labels, codes = _encode(participant, "participant")
    ok = np.asarray(passed, dtype=bool).reshape(-1)
    if ok.size != codes.size:
        raise ValueError(f"passed has {ok.size} values, participant has {codes.size}")
    checks = np.bincount(codes, minlength=len(labels))
    failures = np.bincount(codes, weights=~ok, minlength=len(labels)).astype(int)
    return [
        {
            "participant": labels[i],
            "failures": int(failures[i]),
            "checks": int(checks[i]),
            "reason": (
                f"failed {failures[i]} of {checks[i]} attention checks "
                f"(excluded at {max_failures} or more)"
            ),
        }
        for i in np.flatnonzero(failures >= max_failures)
    ]


def _merge_exclusions(
    first: Sequence[Mapping[str, Any]], more: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """Return one entry per excluded participant, the reasons of both lists joined."""
    merged: dict[Any, dict[str, Any]] = {}
    for entry in [*first, *more]:
        key = _native(entry["participant"])
        if key in merged:
            merged[key]["reason"] += "; " + entry["reason"]
        else:
            merged[key] = dict(entry)
    return list(merged.values())
