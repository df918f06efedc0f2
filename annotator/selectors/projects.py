"""Database reads of the annotator app."""

from __future__ import annotations

import hashlib
from typing import Any

from django.db.models import Count, Max, Q, QuerySet, Sum

from annotator.models import (
    AnnotationProject,
    Assignment,
    Qualification,
    Segment,
    Take,
    TakeFile,
)
from annotator.selectors.annotations import segments_as_arrays
from core_model.labels import fusion


def projects_visible_to(user) -> QuerySet[AnnotationProject]:
    """Return the projects a user may see: all for staff, their own for annotators."""
    projects = AnnotationProject.objects.annotate(
        take_count=Count("takes", distinct=True), total_seconds=Sum("takes__duration")
    ).order_by("slug")
    if user.is_staff:
        return projects
    return projects.filter(annotators=user)


def project_takes(project: AnnotationProject) -> QuerySet[Take, Take]:
    """Return the project's takes with their word counts."""
    return (
        Take.objects.filter(projects=project).annotate(word_count=Count("words")).order_by("stem")
    )


# What the annotation tool plays (the API's media URLs): all a rater's browser ever needs. The
# rest (the raw BVH, TextGrid and facial JSON, and above all the stored BEAT sem/emo labels, which
# on a gold take are the answer key raters are qualified against) is for staff only.
RATER_MEDIA_KINDS = frozenset(
    {
        TakeFile.Kind.WAV,
        TakeFile.Kind.VIDEO,
        TakeFile.Kind.PLAYBACK_MOTION,
        TakeFile.Kind.PLAYBACK_SKELETON,
        TakeFile.Kind.PEAKS,
    }
)


def take_file_for_user(*, user, take_id: int, kind: str) -> TakeFile | None:
    """Return one of a take's files if the user may read it, else None.

    Staff read every file; a rater reads only the played media of takes they hold an assignment
    of (in progress or submitted) in a project they annotate.
    """
    files = TakeFile.objects.select_related("take").filter(take_id=take_id, kind=kind)
    if not user.is_staff:
        if kind not in RATER_MEDIA_KINDS:
            return None
        files = files.filter(
            take__assignments__rater=user,
            take__assignments__project__annotators=user,
            take__assignments__status__in=[Assignment.Status.ACTIVE, Assignment.Status.SUBMITTED],
        )
    return files.first()


def assignment_segment_arrays(assignment: Assignment) -> fusion.Segments:
    """Return an assignment's live segments as fusion arrays (level or emotion, keyword ids)."""

    rows = list(
        assignment.segments.filter(deleted=False)
        .order_by("start", "end")
        .prefetch_related("keywords")
    )
    return segments_as_arrays(rows, semantic=assignment.project.kind == "semantic")


def assignments_visible_to(user) -> QuerySet[Assignment]:
    """Return the assignments a user may read (their own; every one for staff), project and take."""
    assignments = Assignment.objects.select_related("project", "take")
    return assignments if user.is_staff else assignments.filter(rater=user)


def assignment_visible_to(user, assignment_id: int) -> Assignment | None:
    """Return the assignment if the user is its rater or staff, else None."""
    try:
        return assignments_visible_to(user).get(pk=assignment_id)
    except Assignment.DoesNotExist:
        return None


def assignments_of(user) -> QuerySet[Assignment]:
    """Return a user's assignments with their live segment counts, newest first."""
    return (
        Assignment.objects.filter(rater=user)
        .select_related("project", "take")
        .annotate(segment_count=Count("segments", filter=Q(segments__deleted=False)))
        .order_by("-updated_at")
    )


def project_progress(project: AnnotationProject) -> dict:
    """Return the project's takes × raters grid: each cell an assignment with state and time."""
    assignments = (
        Assignment.objects.filter(project=project)
        .select_related("rater", "take")
        .annotate(segment_count=Count("segments", filter=Q(segments__deleted=False)))
        .order_by("take__stem", "rater__username")
    )
    raters = sorted({a.rater.username for a in assignments})
    by_take: dict[int, dict[str, Assignment]] = {}
    for assignment in assignments:
        by_take.setdefault(assignment.take_id, {})[assignment.rater.username] = assignment
    project_takes = project.projecttake_set.select_related(
        "take", "gold_assignment__rater"
    ).order_by("take__stem")
    rows: list[dict[str, Any]] = []
    for project_take in project_takes:
        cells = by_take.get(project_take.take_id, {})
        rows.append(
            {
                "take": project_take.take,
                "gold": project_take.gold_assignment,
                "cells": [cells.get(name) for name in raters],
                "submitted": sum(
                    1
                    for a in cells.values()
                    if a.status == Assignment.Status.SUBMITTED
                    and a.purpose == Assignment.Purpose.WORK
                ),
            }
        )
    totals = {
        "takes": len(rows),
        "complete": sum(1 for row in rows if row["submitted"] >= project.raters_per_take),
        "submitted": sum(row["submitted"] for row in rows),
        "needed": len(rows) * project.raters_per_take,
    }
    return {"raters": raters, "rows": rows, "totals": totals}


def project_labels_stamp(project: AnnotationProject) -> str:
    """Return a digest that changes whenever anything the project's agreement reports read does.

    It covers the assignments (count, statuses, last change, last submission), their segments
    (count, last change), the raters' qualification states and the project's takes.
    """
    work = Assignment.objects.filter(project=project).aggregate(
        n=Count("pk"),
        submitted=Count("pk", filter=Q(status=Assignment.Status.SUBMITTED)),
        changed=Max("updated_at"),
        last_submit=Max("submitted_at"),
    )
    segments = Segment.objects.filter(assignment__project=project).aggregate(
        n=Count("pk"), changed=Max("updated_at")
    )
    qualifications = list(
        Qualification.objects.filter(project=project)
        .order_by("rater_id")
        .values_list("rater_id", "status")
    )
    takes = list(project.takes.order_by("pk").values_list("pk", flat=True))
    state = repr((sorted(work.items()), sorted(segments.items()), qualifications, takes))
    return hashlib.sha256(state.encode()).hexdigest()[:20]


def _segment_keyword_indices(segment: Segment) -> list[int]:
    known = getattr(segment, "keyword_indices", None)
    if known is not None:
        return known
    return sorted(word.index for word in segment.keywords.all())


def segment_payload(segment: Segment) -> dict:
    """Return a segment as the API answers it (its keywords as sorted word indices)."""
    return {
        "id": segment.pk,
        "version": segment.version,
        "start": segment.start,
        "end": segment.end,
        "related": segment.related,
        "level": segment.level,
        "flag": segment.flag,
        "emotion": segment.emotion,
        "keywords": _segment_keyword_indices(segment),
        "updated_at": segment.updated_at,
    }
