"""The annotation tool's endpoints of the project API (config/api.py): schemas and a Router."""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime
from typing import Annotated, Literal

from django.http import Http404, HttpRequest
from django.shortcuts import get_object_or_404
from django.urls import reverse
from ninja import Field, Router, Schema
from pydantic import ConfigDict

from annotator import selectors
from annotator.models import Assignment
from annotator.services import (
    AssignmentReadOnly,
    SegmentData,
    assignment_lease_renew,
    assignment_next,
    assignment_submit,
    segment_delete,
    segment_put,
)
from core_model.formats import EMOTION_CLASS_MAX, SEM_FLAG_LABELS, SEM_LEVEL_MAX, label_vocabulary

router = Router()


# ---------------------------------------------------------------- schemas


class ErrorBody(Schema):
    code: str
    message: str
    details: dict = Field(default_factory=dict)


class ErrorEnvelope(Schema):
    error: ErrorBody


class SegmentOut(Schema):
    id: uuid.UUID
    version: int
    start: float
    end: float
    related: bool | None
    level: int | None
    flag: str
    emotion: int | None
    keywords: list[int]
    updated_at: datetime


class StrictInput(Schema):
    """A request body whose numbers are JSON numbers and flags JSON booleans ("3" or true for a
    number is refused, as is 5.0 for an integer), so a client's bug is an error, not a guess."""

    model_config = ConfigDict(strict=True)


class SegmentWrite(StrictInput):
    base_version: int = Field(ge=0, description="0 for a new segment, else the version edited")
    start: float = Field(ge=0)
    end: float = Field(gt=0)
    related: bool | None = None
    level: int | None = Field(default=None, ge=0, le=SEM_LEVEL_MAX)
    flag: Literal[("", *SEM_FLAG_LABELS)] = ""  # type: ignore[valid-type]
    emotion: int | None = Field(default=None, ge=0, le=EMOTION_CLASS_MAX)
    # Word indices; the bound is the database column's (a larger one made SQLite overflow: 500).
    keywords: list[Annotated[int, Field(ge=0, le=2**31 - 1)]] = Field(
        default_factory=list, max_length=50
    )


class DeletedOut(Schema):
    id: uuid.UUID
    deleted: bool
    version: int


class ProjectOut(Schema):
    slug: str
    name: str
    kind: str
    keywords_required_from_level: int | None
    allow_overlaps: bool


class MediaOut(Schema):
    audio: str
    video: str | None
    playback_motion: str
    playback_skeleton: str
    peaks: str


class TakeOut(Schema):
    id: int
    stem: str
    duration: float
    fps: float
    media: MediaOut


class WordOut(Schema):
    index: int
    start: float
    end: float
    text: str


class LevelOut(Schema):
    level: int
    label: str
    type: str
    intensity: str | None


class EmotionOut(Schema):
    id: int
    name: str


class LabelsOut(Schema):
    """BEAT's label vocabulary (core_model.formats.label_vocabulary): the browser has no copy."""

    levels: list[LevelOut]
    types: list[str]
    graded_types: list[str]
    intensities: list[str]
    flags: list[str]
    emotions: list[EmotionOut]


class AssignmentDetail(Schema):
    id: int
    status: str
    purpose: str
    read_only: bool
    leased_until: datetime | None
    project: ProjectOut
    take: TakeOut
    words: list[WordOut]
    labels: LabelsOut
    segments: list[SegmentOut]


class AssignmentSummary(Schema):
    id: int
    project: str
    take: str
    status: str
    purpose: str
    segment_count: int
    url: str


class HeartbeatIn(StrictInput):
    active_seconds: float = Field(default=0.0, ge=0, le=3600)


class HeartbeatOut(Schema):
    leased_until: datetime | None


class NextAssignment(Schema):
    id: int
    url: str


class NextOut(Schema):
    assignment: NextAssignment | None
    state: str
    completion_code: str | None = None


# ---------------------------------------------------------------- helpers


def _assignment_for(request: HttpRequest, assignment_id: int) -> Assignment:
    """Return an assignment the user may read: their own, or any for staff (404 otherwise)."""
    with _visible_or_404():
        return selectors.assignments_visible_to(request.user).get(pk=assignment_id)


@contextmanager
def _visible_or_404() -> Iterator[None]:
    """Answer 404 for an assignment the user may not see (the lookup raised DoesNotExist)."""
    try:
        yield
    except Assignment.DoesNotExist:
        raise Http404("no such assignment") from None


def _detail(request: HttpRequest, assignment: Assignment) -> dict:
    take = assignment.take

    def media(kind: str) -> str:
        return reverse("annotator:take_file", args=[take.pk, kind])

    kinds = set(take.files.values_list("kind", flat=True))
    segments = assignment.segments.filter(deleted=False).prefetch_related("keywords")
    return {
        "id": assignment.pk,
        "status": assignment.status,
        "purpose": assignment.purpose,
        "read_only": assignment.rater_id != request.user.pk
        or assignment.status == Assignment.Status.SUBMITTED,
        "leased_until": assignment.leased_until,
        "project": assignment.project,
        "take": {
            "id": take.pk,
            "stem": take.stem,
            "duration": take.duration,
            "fps": take.fps,
            "media": {
                "audio": media("wav"),
                "video": media("video") if "video" in kinds else None,
                "playback_motion": media("playback_motion"),
                "playback_skeleton": media("playback_skeleton"),
                "peaks": media("peaks"),
            },
        },
        "words": list(take.words.order_by("index").values("index", "start", "end", "text")),
        "labels": label_vocabulary(),
        "segments": [selectors.segment_payload(s) for s in segments.order_by("start", "end")],
    }


# 503 (code "busy", with Retry-After): the database stayed locked; nothing was written.
_SLUG = re.compile(r"[-a-zA-Z0-9_]+")  # what SlugField accepts

_ERRORS = {
    401: ErrorEnvelope,
    403: ErrorEnvelope,
    404: ErrorEnvelope,
    422: ErrorEnvelope,
    503: ErrorEnvelope,
}


# ---------------------------------------------------------------- endpoints


@router.get("/assignments", response=list[AssignmentSummary], tags=["assignments"])
def my_assignments(request: HttpRequest):
    """List my assignments in every project."""
    return [
        {
            "id": a.pk,
            "project": a.project.slug,
            "take": a.take.stem,
            "status": a.status,
            "purpose": a.purpose,
            "segment_count": a.segment_count,
            "url": reverse("annotator:tool", args=[a.pk]),
        }
        for a in selectors.assignments_of(request.user)
    ]


@router.get(
    "/assignments/{assignment_id}",
    response={200: AssignmentDetail, **_ERRORS},
    tags=["assignments"],
)
def assignment_detail(request: HttpRequest, assignment_id: int):
    """A take's data for the tool: words, fps, duration, media URLs, label sets, my segments."""
    return _detail(request, _assignment_for(request, assignment_id))


@router.post(
    "/assignments/{assignment_id}/heartbeat",
    response={200: HeartbeatOut, 409: ErrorEnvelope, **_ERRORS},
    tags=["assignments"],
)
def heartbeat(request: HttpRequest, assignment_id: int, payload: HeartbeatIn):
    """Renew my lease on the take and add the time I spent on it."""
    assignment = _assignment_for(request, assignment_id)
    if assignment.rater_id != request.user.pk or assignment.status == Assignment.Status.SUBMITTED:
        raise AssignmentReadOnly("only an open assignment of your own takes a heartbeat")
    assignment = assignment_lease_renew(
        assignment=assignment, active_seconds=payload.active_seconds
    )
    return {"leased_until": assignment.leased_until}


@router.post(
    "/assignments/{assignment_id}/submit",
    response={200: AssignmentDetail, 409: ErrorEnvelope, **_ERRORS},
    tags=["assignments"],
)
def submit(request: HttpRequest, assignment_id: int):
    """Submit my annotation of the take (422 lists what is missing)."""
    assignment = assignment_submit(
        assignment=_assignment_for(request, assignment_id), user=request.user
    )
    return _detail(request, assignment)


@router.get(
    "/assignments/{assignment_id}/segments",
    response={200: list[SegmentOut], **_ERRORS},
    tags=["segments"],
)
def segment_list(request: HttpRequest, assignment_id: int):
    """The live segments of an assignment, sorted by start."""
    assignment = _assignment_for(request, assignment_id)
    segments = assignment.segments.filter(deleted=False).prefetch_related("keywords")
    return [selectors.segment_payload(s) for s in segments.order_by("start", "end")]


@router.put(
    "/assignments/{assignment_id}/segments/{segment_id}",
    response={200: SegmentOut, 409: ErrorEnvelope, **_ERRORS},
    tags=["segments"],
)
def segment_write(
    request: HttpRequest, assignment_id: int, segment_id: uuid.UUID, payload: SegmentWrite
):
    """Create or update one of my segments (idempotent; 409 when base_version is stale)."""
    data = SegmentData(
        start=payload.start,
        end=payload.end,
        related=payload.related,
        level=payload.level,
        flag=payload.flag,
        emotion=payload.emotion,
        keywords=tuple(payload.keywords),
    )
    # The service finds and locks the assignment in one statement (no lookup here first).
    with _visible_or_404():
        segment = segment_put(
            assignment_id=assignment_id,
            user=request.user,
            segment_id=segment_id,
            base_version=payload.base_version,
            data=data,
        )
    return selectors.segment_payload(segment)


@router.delete(
    "/assignments/{assignment_id}/segments/{segment_id}",
    response={200: DeletedOut, 409: ErrorEnvelope, **_ERRORS},
    tags=["segments"],
)
def segment_remove(
    request: HttpRequest, assignment_id: int, segment_id: uuid.UUID, base_version: int
):
    """Delete one of my segments (idempotent; 409 when base_version is stale)."""
    with _visible_or_404():
        segment = segment_delete(
            assignment_id=assignment_id,
            user=request.user,
            segment_id=segment_id,
            base_version=base_version,
        )
    if segment is None:
        raise Http404("no such segment")
    return {"id": segment.pk, "deleted": True, "version": segment.version}


@router.post("/projects/{slug}/next", response={200: NextOut, **_ERRORS}, tags=["assignments"])
def next_take(request: HttpRequest, slug: str):
    """Hand me the next take of a project (resume, qualification, or a take that needs raters)."""
    if not _SLUG.fullmatch(slug):
        # No project has such a slug, and PostgreSQL refuses a NUL byte in a query (a 500).
        raise Http404("no such project")
    project = get_object_or_404(selectors.projects_visible_to(request.user), slug=slug)
    result = assignment_next(project=project, rater=request.user)
    assignment = None
    if result.assignment is not None:
        assignment = {
            "id": result.assignment.pk,
            "url": reverse("annotator:tool", args=[result.assignment.pk]),
        }
    return {
        "assignment": assignment,
        "state": result.state,
        "completion_code": result.completion_code,
    }
