"""Descriptive statistics: Likert distributions, median and percentile intervals, durations."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from core_model.stats.study_analysis.base import FloatArray, _ci


def _default_levels(values: FloatArray) -> list[float]:
    if values.size == 0:
        return []
    if np.all(values == np.round(values)):
        return [float(v) for v in np.arange(values.min(), values.max() + 1)]
    return [float(v) for v in np.unique(values)]


def likert_distribution(
    values: npt.ArrayLike, levels: Sequence[float] | None = None
) -> dict[str, Any]:
    """Return {levels, counts, fractions, other} of Likert values for stacked bars."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    lv = np.asarray(_default_levels(v) if levels is None else levels, dtype=np.float64)
    counts = (v[:, None] == lv[None, :]).sum(axis=0) if lv.size else np.zeros(0, dtype=int)
    n = v.size
    return {
        "levels": [int(x) if float(x).is_integer() else float(x) for x in lv.tolist()],
        "counts": [int(c) for c in counts],
        "fractions": [float(c) / n for c in counts] if n else None,
        "other": int(n - counts.sum()),
    }


def _median_ci(values: FloatArray, confidence: float) -> tuple[list[float] | None, str]:
    """Distribution-free CI for the median from order statistics (binomial cdf), as GENEA."""
    n = values.size
    k = np.arange(n + 1)
    ok = k[stats.binom.cdf(k, n, 0.5) <= (1 - confidence) / 2]
    if ok.size == 0:
        return None, f"too few ratings (n = {n}) for a {confidence:.0%} median interval"
    lower = int(ok.max()) + 1  # 1-based order statistic
    ordered = np.sort(values)
    return [float(ordered[lower - 1]), float(ordered[n - lower])], ""


def _percentile_ci(samples: FloatArray, confidence: float) -> tuple[list[float] | None, int, str]:
    valid = samples[np.isfinite(samples)]
    if samples.size == 0:
        return None, 0, "no bootstrap (n_boot = 0)"
    if valid.size < 0.5 * samples.size:
        return None, int(valid.size), "undefined in most bootstrap resamples"
    lo, hi = np.quantile(valid, [(1 - confidence) / 2, (1 + confidence) / 2])
    return _ci(lo, hi), int(valid.size), ""


def duration_summary(minutes: npt.ArrayLike) -> dict[str, Any]:
    """Return n, median, quartiles (linear interpolation), min and max of durations in minutes."""
    values = np.asarray(minutes, dtype=np.float64).reshape(-1)
    values = values[np.isfinite(values)]
    out: dict[str, Any] = {"n": int(values.size), "median": None, "iqr": None, "range": None}
    if values.size:
        q1, median, q3 = np.percentile(values, [25, 50, 75])
        out.update(
            median=float(median),
            iqr=[float(q1), float(q3)],
            range=[float(values.min()), float(values.max())],
        )
    return out
