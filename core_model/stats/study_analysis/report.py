"""The report: the analysis of every question of a study in one JSON-ready dict."""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from core_model.stats.study_analysis.base import (
    CONFIDENCE,
    DEFAULT_COMPARE,
    EXACT_MAX_N,
    _key,
    _native,
)
from core_model.stats.study_analysis.comparisons import _pairwise
from core_model.stats.study_analysis.exclusions import _merge_exclusions, attention_exclusions
from core_model.stats.study_analysis.inputs import (
    _parse_metrics,
    _parse_ratings,
    _question,
    _question_seed,
    _Table,
)
from core_model.stats.study_analysis.p_text import add_p_texts
from core_model.stats.study_analysis.question import (
    _analyse_question,
    _metric_plan,
    _resolve_metrics,
)
from core_model.stats.study_analysis.reliability import _reliability

# What each level's numbers assume about the data, stated with the report.
MODELS: dict[str, str] = {
    "clip_level": (
        "Clip level: one point per clip. Raters are a sample (resampled with replacement) and "
        "each method's clips a sample of that method's clips (resampled within the method); the "
        "methods themselves are fixed, so the pooled correlation speaks about these methods' "
        "clips, not about other methods. Interval and p come from the same two-way bootstrap: p "
        "is the test the bias-shifted interval inverts (p < 0.05 exactly when the 95% interval "
        "excludes 0, up to 4/(resamples + 1))."
    ),
    "within_method": (
        "Within method: the same clips with each method's mean removed from the metric and from "
        "the rating (the repeated-measures correlation): does the metric rank clips of one "
        "method as the raters do? Method differences cannot drive it, so it holds whether the "
        "methods are fixed or a sample; interval and p from the same two-way bootstrap."
    ),
    "method_level": (
        "Method level: one point per method, the methods the units. p is the exact permutation "
        "test over the methods' orderings up to 9 methods, where no interval is given; from 10 "
        "methods on, a Fisher-z interval and the p it inverts."
    ),
    "williams": (
        "Williams' t treats the clips as independent (t with n − 3 df), which clips of one "
        "method are not; the paired bootstrap beside it uses the clip level's two-way model, "
        "so where the two disagree the bootstrap is the one that respects the design."
    ),
    "pairwise": (
        "Method tests: participant means are the units (one per participant and method), and the "
        "study's clips are fixed: a significant pair says that raters like these participants "
        "rate these clips of A and B differently, not that other clips of the methods would "
        "differ. With few clips per method, clip-to-clip differences alone make pairs "
        "significant, more often the more participants there are (the study planner shows the "
        "rate: 27 % at 40 participants with 20 clips per method and a between-clip SD of 0.5); "
        "only more clips per method make the result speak for the methods."
    ),
}


def study_report(
    ratings: Mapping[str, npt.ArrayLike],
    stimulus_metrics: Mapping[str, npt.ArrayLike] | None = None,
    *,
    questions: Sequence[Hashable] | None = None,
    metrics: Sequence[str] | None = None,
    compare: tuple[str, str] | None = DEFAULT_COMPARE,
    extra_compare: Sequence[tuple[str, str]] = (),
    levels: Sequence[float] | Mapping[Hashable, Sequence[float]] | None = None,
    n_boot: int = 2000,
    seed: int = 0,
    confidence: float = CONFIDENCE,
    attention: Mapping[str, npt.ArrayLike] | None = None,
    max_attention_failures: int = 2,
    exclusions: Sequence[Mapping[str, Any]] = (),
    paired_min_overlap: float = 1.0,
    alpha: float = 0.05,
) -> dict[str, Any]:
    """Return the JSON-serialisable analysis of a Likert study (docs/study-analysis.md).

    ``exclusions`` are participants the caller's own rules exclude ({participant, reason}, e.g.
    the study's rule on fast plays); they are left out like those failing attention checks.
    """
    table = _parse_ratings(ratings)
    excluded: list[dict[str, Any]] = []
    if attention is not None:
        excluded = attention_exclusions(
            attention["participant"], attention["passed"], max_failures=max_attention_failures
        )
    excluded = _merge_exclusions(excluded, exclusions)
    out_ids = {_native(e["participant"]) for e in excluded}
    keep = np.ones(table.value.size, dtype=bool)
    if out_ids:
        dropped_codes = [i for i, label in enumerate(table.participants) if label in out_ids]
        keep = ~np.isin(table.participant, dropped_codes)
    excluded_ratings = int(table.value.size - keep.sum())
    table = _Table(
        table.participants,
        table.stimuli,
        table.methods,
        table.questions,
        table.participant[keep],
        table.stimulus[keep],
        table.method[keep],
        table.question[keep],
        table.value[keep],
        table.stimulus_method,
        table.dropped,
    )
    index, columns = _parse_metrics(stimulus_metrics)
    names, compare_pair, compare_reason, extras = _resolve_metrics(
        columns, metrics, compare, extra_compare
    )
    extra_pairs = [pair for _, pair, _ in extras if pair is not None]
    wanted = list(table.questions) if questions is None else [_native(q) for q in questions]
    code_of = {label: i for i, label in enumerate(table.questions)}

    report: dict[str, Any] = {
        "settings": {
            "n_boot": int(n_boot),
            "seed": int(seed),
            "confidence": float(confidence),
            "exact_max_n": EXACT_MAX_N,
            "bootstrap": (
                "two-way percentile bootstrap: participants resampled with replacement, clips "
                "resampled with replacement within each method; 'ci' of a method mean resamples "
                "participants only"
            ),
            "models": dict(MODELS),
            "max_attention_failures": int(max_attention_failures),
            "other_exclusions": len(exclusions),
            "paired_min_overlap": float(paired_min_overlap),
            "alpha": float(alpha),
            "compare": list(compare_pair) if compare_pair else None,
            "extra_compare": [list(pair) for pair in extra_pairs],
        },
        "counts": {
            "ratings": int(table.value.size),
            "participants": int(np.unique(table.participant).size),
            "stimuli": int(np.unique(table.stimulus).size),
            "methods": len(table.methods),
            "excluded_participants": len(excluded),
            "excluded_ratings": excluded_ratings,
            "dropped_ratings": table.dropped,
        },
        "questions": wanted,
        "method_labels": table.methods,
        "metrics": names,
        "excluded": excluded,
        "methods": {_key(m): {} for m in table.methods},
        "correlations": {},
        "correlations_within_method": {},
        "correlations_method_level": {},
        "comparison": {},
        "comparison_extra": {},
        "metric_missing": {},
        "reliability": {},
        "pairwise": {},
        "clips": {},
    }
    for q in wanted:
        qkey = _key(q)
        question = _question(table, code_of.get(q))
        plan = _metric_plan(
            question, index, columns, names, compare_pair, compare_reason, extra_pairs
        )
        q_levels = levels.get(q) if isinstance(levels, Mapping) else levels
        result = _analyse_question(
            question,
            plan,
            levels=q_levels,
            n_boot=n_boot,
            seed=_question_seed(seed, q),
            confidence=confidence,
        )
        for label, summary in result["methods"].items():
            report["methods"][_key(label)][qkey] = summary
        report["correlations"][qkey] = result["correlations"]
        report["correlations_within_method"][qkey] = result["correlations_within_method"]
        report["correlations_method_level"][qkey] = result["correlations_method_level"]
        report["comparison"][qkey] = result["comparison"]
        done = iter(result["comparison_extra"])
        report["comparison_extra"][qkey] = [
            next(done) if pair is not None else {"metrics": None, "requested": asked, "reason": why}
            for asked, pair, why in extras
        ]
        report["metric_missing"][qkey] = result["metric_missing"]
        report["clips"][qkey] = result["clips"]
        report["reliability"][qkey] = _reliability(question)
        report["pairwise"][qkey] = _pairwise(
            question, paired_min_overlap=paired_min_overlap, alpha=alpha
        )
    return add_p_texts(report)
