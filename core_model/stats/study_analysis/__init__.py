"""Statistics of Likert user studies on generated clips (docs/study-analysis.md), pure NumPy/SciPy.

The input is a long table of ratings (one row per answer: participant, stimulus, method, question,
Likert value) plus per-stimulus metrics (SRGR, L1 diversity, …). Every public function returns
plain JSON-serialisable data (dicts, lists, str, int, float, bool, None). A statistic that is
undefined for the data is None with a non-empty ``reason``; degenerate data (one method, constant
ratings, fewer than three clips, nothing left after exclusions) never raises. Malformed input
(arrays of different lengths, a stimulus listed under two methods) raises ValueError.

Bootstrap scheme (docs/study-analysis.md): each replicate draws the question's participants with
replacement and, independently, its clips with replacement within each method; a participant drawn
k times counts k times in every clip mean, a clip drawn k times counts k times in the correlation.
Replicates are weight matrices (bincount of the drawn indices), so a whole batch of replicates is a
few sparse/dense matrix products: no Python loop over ratings, participants or clips per replicate.
A clip-level interval and its p-value come from the same replicates (p inverts the interval);
method-level correlations treat the methods as the units (MODELS says each level's model).

The package, one module per part: ``base`` (shared settings, array types, JSON values),
``inputs`` (the coded tables), ``p_text`` (p-values as text), ``resampling`` (the bootstrap's
draws), ``kernel`` (vectorised weighted correlations), ``point_correlations`` (r, ρ, τ-b and
their p-values, Williams' test), ``descriptives``, ``question`` (one question's descriptives and
correlations on the bootstrap), ``reliability`` (Krippendorff's α), ``comparisons`` (method
pairs), ``exclusions``, ``report`` (:func:`study_report`, the whole analysis) and ``synthetic``
(simulated studies). The names below are the public API.
"""

from __future__ import annotations

from core_model.stats.study_analysis.base import (
    CONFIDENCE,
    DEFAULT_COMPARE,
    EXACT_MAX_N,
    KINDS,
    FloatArray,
    IntArray,
    Seed,
)
from core_model.stats.study_analysis.comparisons import (
    MWU_PERMUTATION_MAX_SPLITS,
    compare_methods,
    holm,
    rank_biserial,
)
from core_model.stats.study_analysis.descriptives import duration_summary, likert_distribution
from core_model.stats.study_analysis.exclusions import attention_exclusions
from core_model.stats.study_analysis.kernel import weighted_correlations
from core_model.stats.study_analysis.p_text import add_p_texts, format_p
from core_model.stats.study_analysis.point_correlations import (
    correlations,
    exact_permutation_pvalues,
    williams_test,
    within_method_correlation,
)
from core_model.stats.study_analysis.question import (
    BOOT_P_METHOD,
    question_correlations,
    summarize_ratings,
)
from core_model.stats.study_analysis.reliability import rater_reliability
from core_model.stats.study_analysis.report import MODELS, study_report
from core_model.stats.study_analysis.resampling import draw_resamples
from core_model.stats.study_analysis.synthetic import synthetic_study

__all__ = [
    "BOOT_P_METHOD",
    "CONFIDENCE",
    "DEFAULT_COMPARE",
    "EXACT_MAX_N",
    "FloatArray",
    "IntArray",
    "KINDS",
    "MODELS",
    "MWU_PERMUTATION_MAX_SPLITS",
    "Seed",
    "add_p_texts",
    "attention_exclusions",
    "compare_methods",
    "correlations",
    "draw_resamples",
    "duration_summary",
    "exact_permutation_pvalues",
    "format_p",
    "holm",
    "likert_distribution",
    "question_correlations",
    "rank_biserial",
    "rater_reliability",
    "study_report",
    "summarize_ratings",
    "synthetic_study",
    "weighted_correlations",
    "williams_test",
    "within_method_correlation",
]
