"""Reads of submitted annotations as fusion arrays: who counts as a rater of each take."""

from __future__ import annotations

from dataclasses import dataclass

from django.db.models import Prefetch

from annotator.models import AnnotationProject, Assignment, Qualification, Segment, Take
from core_model.formats import BEAT_LABEL_FPS
from core_model.labels import fusion


@dataclass
class TakeAnnotations:
    take: Take
    raters: list[str]
    segments: list[fusion.Segments]
    n_frames: int


def segments_as_arrays(rows: list[Segment], *, semantic: bool) -> fusion.Segments:
    """Return segment rows as fusion arrays: level (semantic) or class (emotion), keyword ids."""
    values = [
        (row.level or 0) if semantic else (row.emotion if row.emotion is not None else 0)
        for row in rows
    ]
    keywords = [sorted(word.index for word in row.keywords.all()) for row in rows]
    return fusion.Segments.build(
        starts=[row.start for row in rows],
        ends=[row.end for row in rows],
        values=values,
        keywords=keywords if semantic else None,
    )


def project_annotations(
    project: AnnotationProject, *, fps: float = BEAT_LABEL_FPS, take: Take | None = None
) -> list[TakeAnnotations]:
    """Return, per take, the counted raters' segments: submitted work, qualified, not excluded.

    A rater with a qualification record counts only once it passed; raters imported from BEAT
    files have none and count.
    """
    semantic = project.kind == AnnotationProject.Kind.SEMANTIC
    not_passed = Qualification.objects.filter(project=project).exclude(
        status=Qualification.Status.PASSED
    )
    live = Segment.objects.filter(deleted=False).order_by("start", "end")
    if semantic:
        live = live.prefetch_related("keywords")
    assignments = (
        Assignment.objects.filter(
            project=project, purpose=Assignment.Purpose.WORK, status=Assignment.Status.SUBMITTED
        )
        .exclude(rater__in=not_passed.values("rater"))
        .select_related("rater")
        .prefetch_related(Prefetch("segments", queryset=live, to_attr="live_segments"))
        .order_by("rater__username")
    )
    takes = project.takes.order_by("stem")
    if take is not None:
        assignments = assignments.filter(take=take)
        takes = takes.filter(pk=take.pk)
    by_take: dict[int, list[Assignment]] = {}
    for assignment in assignments:
        by_take.setdefault(assignment.take_id, []).append(assignment)
    result = []
    for each in takes:
        rated = by_take.get(each.pk, [])
        result.append(
            TakeAnnotations(
                take=each,
                raters=[a.rater.username for a in rated],
                segments=[
                    segments_as_arrays(a.live_segments, semantic=semantic)  # type: ignore[attr-defined]
                    for a in rated
                ],
                n_frames=fusion.frame_count(each.duration, fps),
            )
        )
    return result
