"""Qualification of raters on gold takes (DESIGN §4): agreement with the staff's gold annotation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from django.db import transaction
from django.utils import timezone

from annotator.models import AnnotationProject, Assignment, ProjectTake, Qualification
from annotator.selectors import assignment_segment_arrays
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


def qualification_evaluate(*, project: AnnotationProject, rater) -> Qualification:
    """Return the rater's qualification decided from their submitted gold-take annotations."""
    with transaction.atomic():
        qualification, _ = Qualification.objects.select_for_update().get_or_create(
            project=project, rater=rater
        )
        per_take = {}
        measures = []
        golds = ProjectTake.objects.filter(
            project=project, gold_assignment__isnull=False
        ).select_related("gold_assignment__take", "take")
        for project_take in golds:
            candidate = Assignment.objects.filter(
                project=project,
                take=project_take.take,
                rater=rater,
                status=Assignment.Status.SUBMITTED,
            ).first()
            if candidate is None:
                return qualification
            measure = gold_agreement(
                gold=project_take.gold_assignment, candidate=candidate, kind=project.kind
            )
            value = measure.value if measure.value is not None else 0.0
            per_take[project_take.take.stem] = {"value": value, "reason": measure.reason}
            measures.append(measure)
        if not measures:
            return qualification
        qualification.score = gold_score(measures)
        qualification.details = {"per_take": per_take, "threshold": project.qualification_threshold}
        passed = qualification.score >= project.qualification_threshold
        qualification.status = (
            Qualification.Status.PASSED if passed else Qualification.Status.FAILED
        )
        qualification.decided_at = timezone.now()
        qualification.save()
        return qualification
