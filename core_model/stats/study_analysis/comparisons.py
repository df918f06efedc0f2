"""Method comparisons: per method pair a Wilcoxon or Mann–Whitney test, Holm-adjusted."""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from core_model.stats.study_analysis.base import FloatArray, _f
from core_model.stats.study_analysis.inputs import _Question, _question_from_arrays
from core_model.stats.study_analysis.resampling import _sum_by

# Mann–Whitney with ties and a small sample: exhaustive permutations when there are at most this
# many splits (scipy's PermutationMethod default n_resamples, so the enumeration is complete).
MWU_PERMUTATION_MAX_SPLITS = 9999


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Return Holm–Bonferroni adjusted p-values (None stays None and is not counted)."""
    index = [i for i, p in enumerate(pvalues) if p is not None and math.isfinite(p)]
    out: list[float | None] = [None] * len(pvalues)
    if not index:
        return out
    ps = np.array([pvalues[i] for i in index], dtype=np.float64)
    m = ps.size
    order = np.argsort(ps, kind="stable")
    adjusted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * ps[order]))
    for rank, j in enumerate(order):
        out[index[j]] = float(adjusted[rank])
    return out


def rank_biserial(x: npt.ArrayLike, y: npt.ArrayLike, *, paired: bool) -> float | None:
    """Return the rank-biserial correlation of x vs y (> 0: x higher), matched if paired."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if paired:
        d = x - y
        d = d[d != 0]
        if d.size == 0:
            return None
        ranks = stats.rankdata(np.abs(d))
        return float((ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum())
    if x.size == 0 or y.size == 0:
        return None
    ranks = stats.rankdata(np.concatenate([x, y]))
    u = ranks[: x.size].sum() - x.size * (x.size + 1) / 2
    return float(2 * u / (x.size * y.size) - 1)


def _wilcoxon(a: FloatArray, b: FloatArray) -> tuple[float | None, float | None, str, str]:
    d = a - b
    n = d.size
    if n == 0 or np.all(d == 0):
        return None, None, "", "all paired differences are zero" if n else "no pairs"
    nonzero = np.abs(d[d != 0])
    has_ties = np.unique(nonzero).size < nonzero.size
    zeros = n - nonzero.size
    # Mirrors scipy 1.17's method="auto" so that the label says what was computed.
    if n > 50:
        method, label = "asymptotic", "normal approximation (tie-corrected)"
    elif not has_ties and zeros == 0:
        method, label = "exact", "exact"
    elif n <= 13:
        method, label = stats.PermutationMethod(), f"exact permutation (2^{n} sign flips)"
    else:
        method, label = "asymptotic", "normal approximation (tie-corrected)"
    res = stats.wilcoxon(a, b, zero_method="wilcox", method=method)
    return _f(res.statistic), _f(res.pvalue), label, ""


def _mannwhitney(a: FloatArray, b: FloatArray) -> tuple[float | None, float | None, str, str]:
    if a.size == 0 or b.size == 0:
        return None, None, "", "a method has no participants"
    pooled = np.concatenate([a, b])
    if np.ptp(pooled) == 0:
        return float(a.size * b.size / 2), None, "", "all participant means are equal"
    ties = np.unique(pooled).size < pooled.size
    small = min(a.size, b.size) <= 8
    if small and not ties:
        method, label = "exact", "exact"
    elif small and math.comb(a.size + b.size, a.size) <= MWU_PERMUTATION_MAX_SPLITS:
        splits = math.comb(a.size + b.size, a.size)
        method, label = stats.PermutationMethod(), f"exact permutation ({splits} splits)"
    else:
        method, label = "asymptotic", "normal approximation (tie-corrected, continuity)"
    res = stats.mannwhitneyu(a, b, method=method)
    return _f(res.statistic), _f(res.pvalue), label, ""


# What `statistic` of a pairwise row is (scipy's two-sided statistics).
_STATISTIC_NAMES = {
    "wilcoxon": "W = min(T+, T−), the smaller signed-rank sum",
    "mannwhitney": "U of method a",
}


def compare_methods(
    participant: npt.ArrayLike,
    method: npt.ArrayLike,
    value: npt.ArrayLike,
    *,
    paired_min_overlap: float = 1.0,
    alpha: float = 0.05,
) -> list[dict[str, Any]]:
    """Return a Wilcoxon or Mann–Whitney test per method pair, Holm-adjusted."""
    question = _question_from_arrays(participant, None, method, value)
    return _pairwise(question, paired_min_overlap=paired_min_overlap, alpha=alpha)


def _pairwise(
    question: _Question, *, paired_min_overlap: float, alpha: float
) -> list[dict[str, Any]]:
    methods = len(question.methods)
    shape = (question.n_participants, methods)
    flat = question.participant * methods + question.rating_method
    counts = _sum_by(flat, None, shape[0] * shape[1]).reshape(shape)
    sums = _sum_by(flat, question.value, shape[0] * shape[1]).reshape(shape)
    means = np.divide(sums, counts, out=np.full(shape, np.nan), where=counts > 0)
    rated = counts > 0
    results = []
    for i, j in combinations(range(methods), 2):
        a_raters, b_raters = rated[:, i], rated[:, j]
        both = a_raters & b_raters
        either = int((a_raters | b_raters).sum())
        paired = either > 0 and both.sum() >= max(1, paired_min_overlap * either)
        entry: dict[str, Any] = {
            "a": question.methods[i],
            "b": question.methods[j],
            "test": "wilcoxon" if paired else "mannwhitney",
            "unit": "participant mean",
            "n_a": int(a_raters.sum()),
            "n_b": int(b_raters.sum()),
            "n_pairs": int(both.sum()) if paired else 0,
            "n_dropped": int(either - both.sum()) if paired else 0,
            "mean_a": _f(np.nanmean(means[a_raters, i])) if a_raters.any() else None,
            "mean_b": _f(np.nanmean(means[b_raters, j])) if b_raters.any() else None,
        }
        note = ""
        if paired:
            xa, xb = means[both, i], means[both, j]
            stat, p, label, reason = _wilcoxon(xa, xb)
            effect = rank_biserial(xa, xb, paired=True)
            if effect is None and xa.size:
                effect = 0.0  # every difference is zero
        else:
            xa, xb = means[a_raters, i], means[b_raters, j]
            stat, p, label, reason = _mannwhitney(xa, xb)
            effect = rank_biserial(xa, xb, paired=False)
            if both.any():
                note = (
                    f"{int(both.sum())} of the {either} participants rated both methods: the "
                    "groups overlap, which Mann–Whitney does not model"
                )
        entry.update(
            statistic=stat,
            statistic_name=_STATISTIC_NAMES[entry["test"]],
            p=p,
            p_method=label or None,
            rank_biserial=effect,
        )
        entry["reason"] = reason
        entry["note"] = note
        results.append(entry)
    adjusted = holm([r["p"] if r["p"] is not None else None for r in results])
    for entry, p_holm in zip(results, adjusted, strict=True):
        entry["p_holm"] = p_holm
        entry["significant"] = bool(p_holm is not None and p_holm < alpha)
    return results
