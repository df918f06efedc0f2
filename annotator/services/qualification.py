"""Qualification of raters on gold takes (docs/design/annotation.md#qualification): agreement with the staff's gold annotation."""

from __future__ import annotations

from django.db import transaction
from django.utils import timezone

from annotator.models import AnnotationProject, Assignment, ProjectTake, Qualification
from annotator.selectors import gold_agreement, gold_score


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
            gold = project_take.gold_assignment
            if candidate is None or gold is None:  # gold: never None (the filter above)
                return qualification
            measure = gold_agreement(gold=gold, candidate=candidate, kind=project.kind)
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
