"""Rater reliability: Krippendorff's α (ordinal and interval) of the raters × stimuli matrix."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from core_model.labels.agreement import krippendorff_alpha
from core_model.stats.study_analysis.base import _f
from core_model.stats.study_analysis.inputs import _Question, _question_from_arrays
from core_model.stats.study_analysis.resampling import _sum_by


def rater_reliability(
    participant: npt.ArrayLike, stimulus: npt.ArrayLike, value: npt.ArrayLike
) -> dict[str, Any]:
    """Return Krippendorff's α (ordinal, interval) of the raters × stimuli matrix."""
    question = _question_from_arrays(participant, stimulus, None, value)
    return _reliability(question)


def _reliability(question: _Question) -> dict[str, Any]:
    shape = (question.n_participants, question.n_stimuli)
    flat = question.participant * question.n_stimuli + question.stimulus
    size = shape[0] * shape[1]
    counts = _sum_by(flat, None, size).reshape(shape)
    sums = _sum_by(flat, question.value, size).reshape(shape)
    matrix = np.divide(sums, counts, out=np.full(shape, np.nan), where=counts > 0)
    out: dict[str, Any] = {
        "alpha_ordinal": None,
        "alpha_interval": None,
        "n_raters": shape[0],
        "n_stimuli": shape[1],
        "n_pairable": 0,
        "reason": "",
    }
    if shape[0] < 2 or shape[1] < 1:
        out["reason"] = "α needs at least 2 raters"
        return out
    reasons = []
    for level in ("ordinal", "interval"):
        measure = krippendorff_alpha(matrix, level=level)
        out[f"alpha_{level}"] = _f(measure.value)
        out["n_pairable"] = int(measure.n)
        if measure.value is None:
            reasons.append(measure.reason)
    out["reason"] = "; ".join(dict.fromkeys(reasons))
    return out
