"""Writes of one rater's segments: idempotent, versioned, validated against the project's rules."""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field

from django.db import transaction
from django.db.models import Q

from annotator.models import AnnotationProject, Assignment, Segment, Word
from annotator.selectors import assignments_visible_to, segment_payload
from annotator.services.leases import assignment_lease_check, assignment_lease_renew
from common.errors import DomainError
from core_model.formats import EMOTION_CLASS_MAX, SEM_LEVEL_MAX

# Segment edges are stored at millisecond resolution (docs/design/annotation.md#segments).
TIME_DECIMALS = 3
# Edges this close count as touching, not overlapping (float noise from the browser).
TOUCH_TOLERANCE_S = 0.0005


class SegmentProblem(DomainError):
    """A write refused for a domain rule; `field` and `details` say which."""

    status = 422

    def __init__(self, message: str, *, field: str = "", **details) -> None:
        super().__init__("validation", message, {"field": field, **details} if field else details)
        self.field = field


class SegmentConflict(DomainError):
    """A write based on a version that is no longer current; details hold the current one."""

    status = 409

    def __init__(self, current: Segment | None) -> None:
        payload = segment_payload(current) if current is not None else None
        super().__init__("conflict", "the segment was changed elsewhere", {"current": payload})
        self.current = current


class AssignmentReadOnly(DomainError):
    """The assignment cannot be changed (submitted, released, or not the viewer's)."""

    status = 403

    def __init__(self, message: str) -> None:
        super().__init__("read_only", message)


@dataclass(frozen=True)
class SegmentData:
    start: float
    end: float
    related: bool | None = None
    level: int | None = None
    flag: str = ""
    emotion: int | None = None
    keywords: tuple[int, ...] = field(default_factory=tuple)


def _assignment_locked(assignment_id: int, user) -> Assignment:
    # One statement finds the assignment (DoesNotExist when the user may not see it), reads its
    # project and take, and locks its row: every write of its segments queues here. Only its
    # row (OF self): PostgreSQL would otherwise lock the project and take that all raters share.
    visible = assignments_visible_to(user)
    return visible.select_for_update(of=("self",)).get(pk=assignment_id)


def _check_writable(assignment: Assignment, user) -> None:
    if assignment.rater_id != user.pk:
        raise AssignmentReadOnly("only the rater of an assignment may change it")
    if assignment.status == Assignment.Status.SUBMITTED:
        raise AssignmentReadOnly("the assignment is submitted")
    assignment_lease_check(assignment=assignment)


def _validated(data: SegmentData, *, assignment: Assignment) -> SegmentData:
    project = assignment.project
    start, end = round(data.start, TIME_DECIMALS), round(data.end, TIME_DECIMALS)
    duration = assignment.take.duration
    if not (0 <= start < end):
        raise SegmentProblem("a segment needs 0 ≤ start < end", field="start")
    if end > duration + 10**-TIME_DECIMALS:
        raise SegmentProblem(
            f"the segment ends after the take ({end:.3f} s > {duration:.3f} s)", field="end"
        )
    # An end a rounding step past the take is clipped to it; the length counts after that.
    end = min(end, round(duration, TIME_DECIMALS))
    shortest = 1 / assignment.take.fps
    if end - start < shortest - 10**-TIME_DECIMALS / 2:
        raise SegmentProblem(
            f"a segment must last at least one frame ({shortest * 1000:.1f} ms at "
            f"{assignment.take.fps:g} fps); {start:.3f}–{end:.3f} s is shorter",
            field="end",
        )
    if project.kind == AnnotationProject.Kind.SEMANTIC:
        if data.emotion is not None:
            raise SegmentProblem("semantic segments carry no emotion", field="emotion")
        if data.level is not None and not 0 <= data.level <= SEM_LEVEL_MAX:
            raise SegmentProblem(f"the level must be 0–{SEM_LEVEL_MAX}", field="level")
        if data.flag not in Segment.Flag.values:
            raise SegmentProblem(f"unknown flag {data.flag!r}", field="flag")
    else:
        if data.level is not None or data.keywords or data.flag:
            raise SegmentProblem("emotion segments carry no level, flag or keywords", field="level")
        if data.emotion is not None and not 0 <= data.emotion <= EMOTION_CLASS_MAX:
            raise SegmentProblem(
                f"the emotion class must be 0–{EMOTION_CLASS_MAX}", field="emotion"
            )
    return SegmentData(
        start=start,
        end=end,
        related=data.related,
        level=data.level,
        flag=data.flag,
        emotion=data.emotion,
        keywords=tuple(sorted(set(data.keywords))),
    )


def _keyword_words(assignment: Assignment, indices: tuple[int, ...]) -> list[Word]:
    if not indices:
        return []  # most autosaves carry no keywords; an empty IN () is still compiled
    words = list(Word.objects.filter(take_id=assignment.take_id, index__in=indices))
    if len(words) != len(indices):
        missing = sorted(set(indices) - {w.index for w in words})
        raise SegmentProblem(
            f"no word with index {missing} in this take", field="keywords", missing=missing
        )
    return words


def _segment_and_clash(
    assignment: Assignment, segment_id: uuid.UUID, data: SegmentData
) -> tuple[Segment | None, Segment | None]:
    """Return the segment with this id (any rater's) and the first live one `data` would overlap."""
    # One query for both. No FOR UPDATE: every write of an assignment's segments locks the
    # assignment row first, so the rows read here cannot change before this write commits.
    wanted = Q(pk=segment_id)
    if not assignment.project.allow_overlaps:
        wanted |= Q(
            assignment=assignment,
            deleted=False,
            start__lt=data.end - TOUCH_TOLERANCE_S,
            end__gt=data.start + TOUCH_TOLERANCE_S,
        )
    rows = list(Segment.objects.filter(wanted).order_by("start", "pk"))
    current = next((row for row in rows if row.pk == segment_id), None)
    clash = next((row for row in rows if row.pk != segment_id), None)
    return current, clash


def segment_content(segment: Segment) -> SegmentData:
    """Return a segment's content as SegmentData (keyword word indices sorted)."""
    return SegmentData(
        start=segment.start,
        end=segment.end,
        related=segment.related,
        level=segment.level,
        flag=segment.flag,
        emotion=segment.emotion,
        keywords=tuple(sorted(segment.keywords.values_list("index", flat=True))),
    )


def segment_put(
    *,
    assignment_id: int,
    user,
    segment_id: uuid.UUID,
    base_version: int,
    data: SegmentData,
) -> Segment:
    """Return the segment after creating or updating it; retries of an applied write are no-ops.

    Assignment.DoesNotExist when the user may not see the assignment.
    """
    with transaction.atomic():
        assignment = _assignment_locked(assignment_id, user)
        _check_writable(assignment, user)
        clean = _validated(data, assignment=assignment)
        words = _keyword_words(assignment, clean.keywords)
        current, clash = _segment_and_clash(assignment, segment_id, clean)
        if current is not None:
            if current.assignment_id != assignment.pk:
                # A uuid of someone else's segment: answer as if it did not exist here.
                raise SegmentConflict(None)
            retry = current.version == base_version + 1 and not current.deleted
            if retry and segment_content(current) == clean:
                return current
            if current.version != base_version:
                raise SegmentConflict(None if current.deleted else current)
        elif base_version != 0:
            raise SegmentConflict(None)
        if clash is not None:
            raise SegmentProblem(
                f"overlaps another segment ({clash.start:.3f}–{clash.end:.3f} s)",
                field="start",
                overlaps=str(clash.pk),
            )
        created = current is None
        if current is None:
            current = Segment(id=segment_id, assignment=assignment, version=1)
        else:
            current.version += 1
        current.start, current.end = clean.start, clean.end
        current.related, current.level, current.flag = clean.related, clean.level, clean.flag
        current.emotion = clean.emotion
        # A write based on a tombstone's version brings the segment back (undo of a delete).
        current.deleted = False
        current.save()
        if words:
            current.keywords.set(words)
        elif not created:
            current.keywords.clear()  # one DELETE; set([]) reads the old keywords first
        # The response lists the keywords; this spares reading them back.
        current.keyword_indices = list(clean.keywords)  # type: ignore[attr-defined]
        assignment_lease_renew(assignment=assignment)
        return current


def segment_delete(
    *, assignment_id: int, user, segment_id: uuid.UUID, base_version: int
) -> Segment | None:
    """Return the deleted segment (a tombstone), or None if it never existed; repeats are no-ops.

    Assignment.DoesNotExist when the user may not see the assignment.
    """
    with transaction.atomic():
        assignment = _assignment_locked(assignment_id, user)
        _check_writable(assignment, user)
        current = (
            Segment.objects.select_for_update(of=("self",))
            .filter(pk=segment_id, assignment=assignment)
            .order_by("pk")
            .first()
        )
        if current is None:
            return None
        if current.deleted:
            return current
        if current.version != base_version:
            raise SegmentConflict(current)
        current.deleted = True
        current.version += 1
        current.save(update_fields=["deleted", "version", "updated_at"])
        assignment_lease_renew(assignment=assignment)
        return current


def assignment_problems(assignment: Assignment) -> list[dict]:
    """Return what blocks submitting: missing levels, classes or required keywords."""
    project = assignment.project
    problems = []
    segments = (
        assignment.segments.filter(deleted=False)
        .order_by("start", "end")
        .prefetch_related("keywords")
    )
    for segment in segments:
        if project.kind == AnnotationProject.Kind.SEMANTIC:
            if segment.level is None and not segment.flag:
                problems.append({"segment": str(segment.pk), "problem": "no level chosen"})
            threshold = project.keywords_required_from_level
            if (
                threshold is not None
                and segment.level is not None
                and segment.level >= threshold
                and not segment.keywords.exists()
            ):
                problems.append(
                    {
                        "segment": str(segment.pk),
                        "problem": f"keywords required for level ≥ {threshold}",
                    }
                )
        elif segment.emotion is None:
            problems.append({"segment": str(segment.pk), "problem": "no emotion class chosen"})
    return problems
