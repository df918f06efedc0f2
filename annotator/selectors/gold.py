"""Reads of a rater's agreement with gold (qualification, docs/design/annotation.md#qualification): per take and overall."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from annotator.models import AnnotationProject, Assignment
from annotator.selectors.projects import assignment_segment_arrays
from core_model.formats import BEAT_LABEL_FPS
from core_model.labels import agreement, fusion


def gold_agreement(*, gold: Assignment, candidate: Assignment, kind: str) -> agreement.Measure:
    """Return a rater's agreement with gold on one take: presence κ (semantic) or accuracy (emotion)."""
    n_frames = fusion.frame_count(gold.take.duration, BEAT_LABEL_FPS)
    raters = [assignment_segment_arrays(gold), assignment_segment_arrays(candidate)]
    if kind == AnnotationProject.Kind.SEMANTIC:
        levels = fusion.label_matrix(raters, n_frames=n_frames, fps=BEAT_LABEL_FPS, fill=0)
        presence = (levels >= 1).astype(np.int16)
        kappa = agreement.cohen_kappa(presence).pair(0, 1)
        if kappa.defined:
            return kappa
        # κ is undefined when a row holds one label only (say, no gesture anywhere); then the
        # raw share of agreeing frames is the fairest score left.
        raw = agreement.percent_agreement(presence).pair(0, 1)
        return agreement.Measure(raw.value, f"κ undefined ({kappa.reason}); raw agreement", raw.n)
    classes = fusion.label_matrix(
        raters, n_frames=n_frames, fps=BEAT_LABEL_FPS, fill=fusion.NO_LABEL
    )
    return agreement.percent_agreement(classes).pair(0, 1)


def gold_score(measures: Sequence[agreement.Measure]) -> float:
    """Return a rater's qualification score: the mean over the gold takes of their agreement with
    gold, a take where it is undefined counting 0."""
    return float(np.mean([m.value if m.value is not None else 0.0 for m in measures]))
