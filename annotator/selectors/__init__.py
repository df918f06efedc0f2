"""The annotator's reads, one module per concern; other apps import them from here."""

from __future__ import annotations

from annotator.selectors.agreement import (
    MeasureInfo,
    counts_text,
    gold_report,
    interval_text,
    measure_info,
    project_agreement_report,
    project_agreement_report_cached,
)
from annotator.selectors.annotations import (
    TakeAnnotations,
    project_annotations,
    segments_as_arrays,
)
from annotator.selectors.gold import (
    gold_agreement,
    gold_score,
)
from annotator.selectors.projects import (
    assignment_segment_arrays,
    assignment_visible_to,
    assignments_of,
    assignments_visible_to,
    project_labels_stamp,
    project_progress,
    project_takes,
    projects_visible_to,
    segment_payload,
    take_file_for_user,
)

__all__ = [
    "MeasureInfo",
    "TakeAnnotations",
    "assignment_segment_arrays",
    "assignment_visible_to",
    "assignments_of",
    "assignments_visible_to",
    "counts_text",
    "gold_agreement",
    "gold_report",
    "gold_score",
    "interval_text",
    "measure_info",
    "project_agreement_report",
    "project_agreement_report_cached",
    "project_annotations",
    "project_labels_stamp",
    "project_progress",
    "project_takes",
    "projects_visible_to",
    "segment_payload",
    "segments_as_arrays",
    "take_file_for_user",
]
