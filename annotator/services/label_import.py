"""Importing BEAT sem/emo files as one rater's submitted annotations (docs/design/annotation.md#import)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from django.contrib.auth import get_user_model
from django.db import transaction
from django.utils import timezone

from annotator.models import AnnotationProject, Assignment, Segment, Take
from common.errors import DomainError
from core_model.formats import FormatError, normalize_word, read_emo, read_sem

_KEYWORD_SPLIT = re.compile(r"[\s,;]+")


class LabelImportError(DomainError):
    """A label file that cannot be imported; nothing was written."""

    status = 400

    def __init__(self, message: str = "") -> None:
        super().__init__("label_import", message)


@dataclass
class TakeLabels:
    take: Take
    path: Path
    rows: list  # SemRow | EmoRow
    keywords: list[list[int]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    # Per row, whether the rater said the gesture relates to the speech (None: not said, so it
    # follows the level as in BEAT's files: level 2 and up is related).
    related: list[bool | None] = field(default_factory=list)


def keyword_occurrence(
    keyword: str, *, start: float, end: float, normalized_words, word_starts, word_ends
) -> int | None:
    """Return the position of the occurrence of `keyword` nearest to [start, end], or None.

    `normalized_words` are the transcript's words passed through normalize_word, so case and
    punctuation are ignored; an overlapping occurrence is at distance 0; ties go to the earliest.
    """
    wanted = normalize_word(keyword)
    matches = np.flatnonzero(np.asarray(normalized_words, dtype=object) == wanted)
    if matches.size == 0:
        return None
    starts = np.asarray(word_starts)[matches]
    ends = np.asarray(word_ends)[matches]
    distance = np.maximum(0.0, np.maximum(starts - end, start - ends))
    return int(matches[np.argmin(distance)])


def _labels_for_take(
    take: Take, path: Path, kind: str, *, skip_unknown_keywords: bool
) -> TakeLabels:
    try:
        rows: list[Any] = (
            read_sem(path) if kind == AnnotationProject.Kind.SEMANTIC else read_emo(path)
        )
    except FormatError as error:
        raise LabelImportError(str(error)) from error
    labels = TakeLabels(take=take, path=path, rows=rows)
    if kind != AnnotationProject.Kind.SEMANTIC:
        return labels
    words = list(take.words.order_by("index").values_list("index", "start", "end", "text"))
    indices = [w[0] for w in words]
    normalized = [normalize_word(w[3]) for w in words]
    starts, ends = [w[1] for w in words], [w[2] for w in words]
    for line, row in enumerate(rows, start=1):
        found = []
        for token in filter(None, _KEYWORD_SPLIT.split(row.keywords.strip())):
            position = keyword_occurrence(
                token,
                start=row.start,
                end=row.end,
                normalized_words=normalized,
                word_starts=starts,
                word_ends=ends,
            )
            if position is None:
                message = f"{path}:{line}: keyword {token!r} does not occur in {take.stem}'s words"
                if not skip_unknown_keywords:
                    raise LabelImportError(message)
                labels.warnings.append(message)
                continue
            found.append(indices[position])
        labels.keywords.append(sorted(set(found)))
    return labels


def labels_import(
    *,
    project: AnnotationProject,
    username: str,
    directory: Path,
    purpose: str = Assignment.Purpose.WORK,
    stems: list[str] | None = None,
    skip_unknown_keywords: bool = False,
) -> list[TakeLabels]:
    """Return the takes imported from DIR/sem/*.txt or DIR/emo/*.csv as one rater's submissions.

    Every file is read and checked before anything is written; the rater is created (without a
    usable password) when missing; a take the rater already annotated is refused.
    """
    folder, suffix = (
        ("sem", ".txt") if project.kind == AnnotationProject.Kind.SEMANTIC else ("emo", ".csv")
    )
    label_dir = Path(directory) / folder
    if not label_dir.is_dir():
        raise LabelImportError(f"{label_dir}: no such folder (a {project.kind} project reads it)")
    takes = {t.stem: t for t in project.takes.all()}
    files = sorted(label_dir.glob(f"*{suffix}"))
    if stems is not None:
        files = [f for f in files if f.stem in stems]
    unknown = [f.name for f in files if f.stem not in takes]
    if unknown:
        raise LabelImportError(
            f"{label_dir}: no take of {project.slug} matches {', '.join(unknown)}"
        )
    if not files:
        raise LabelImportError(f"{label_dir}: no *{suffix} files to import")
    parsed = [
        _labels_for_take(
            takes[f.stem], f, project.kind, skip_unknown_keywords=skip_unknown_keywords
        )
        for f in files
    ]
    labels_write(project=project, username=username, parsed=parsed, purpose=purpose)
    return parsed


def labels_write(
    *,
    project: AnnotationProject,
    username: str,
    parsed: list[TakeLabels],
    purpose: str = Assignment.Purpose.WORK,
) -> None:
    """Write parsed label rows as one rater's submitted assignments, atomically."""
    user_model = get_user_model()
    with transaction.atomic():
        rater = user_model.objects.filter(username=username).first()
        if rater is None:
            rater = user_model(username=username)
            rater.set_unusable_password()
            rater.save()
        done = set(
            Assignment.objects.filter(project=project, rater=rater).values_list(
                "take__stem", flat=True
            )
        )
        clash = sorted(done & {labels.take.stem for labels in parsed})
        if clash:
            raise LabelImportError(
                f"{username} already has annotations of {', '.join(clash)} in {project.slug}"
            )
        project.annotators.add(rater)
        now = timezone.now()
        for labels in parsed:
            assignment = Assignment.objects.create(
                project=project,
                take=labels.take,
                rater=rater,
                purpose=purpose,
                status=Assignment.Status.SUBMITTED,
                submitted_at=now,
            )
            _segments_create(assignment, labels, project.kind)


def _segments_create(assignment: Assignment, labels: TakeLabels, kind: str) -> None:
    duration = labels.take.duration
    segments = []
    for number, row in enumerate(labels.rows):
        start, end = round(min(row.start, duration), 3), round(min(row.end, duration), 3)
        segment = Segment(assignment=assignment, start=start, end=end)
        if kind == AnnotationProject.Kind.SEMANTIC:
            said = labels.related[number] if number < len(labels.related) else None
            segment.level = row.level
            segment.flag = row.label if row.level is None else ""
            segment.related = said if said is not None or row.level is None else row.level >= 2
        else:
            segment.emotion = row.class_id
        segments.append(segment)
    Segment.objects.bulk_create(segments)
    if kind == AnnotationProject.Kind.SEMANTIC:
        words = {w.index: w for w in labels.take.words.all()}
        through = Segment.keywords.through
        through.objects.bulk_create(
            through(segment_id=segment.pk, word_id=words[index].pk)
            for segment, indices in zip(segments, labels.keywords, strict=True)
            for index in indices
        )
