"""The annotator's writes, one module per concern; other apps import them from here."""

from __future__ import annotations

from annotator.services.assignments import (
    NextTake,
    SubmitProblems,
    assignment_gold_start,
    assignment_next,
    assignment_reassign,
    assignment_release,
    assignment_reopen,
    assignment_submit,
    project_take_gold_set,
)
from annotator.services.interchange import (
    eaf_export,
    via3_export,
    via3_import,
)
from annotator.services.label_export import (
    ExportError,
    GestureRow,
    labels_export,
    read_gestures,
    write_gestures,
)
from annotator.services.label_import import (
    LabelImportError,
    TakeLabels,
    keyword_occurrence,
    labels_import,
    labels_write,
)
from annotator.services.leases import (
    LeaseLost,
    assignment_lease_check,
    assignment_lease_renew,
    lease_grant,
    slot_holders,
    slots_taken,
)
from annotator.services.onboarding import (
    rater_join,
    raters_invite,
)
from annotator.services.qualification import (
    qualification_evaluate,
)
from annotator.services.segments import (
    AssignmentReadOnly,
    SegmentConflict,
    SegmentData,
    SegmentProblem,
    assignment_problems,
    segment_content,
    segment_delete,
    segment_put,
)
from annotator.services.takes import (
    MAX_IMPORT_RESUMES,
    ImportOutcome,
    import_job_create,
    import_job_execute,
    import_jobs_recover,
    project_annotators_add,
    project_get_or_create,
    take_import,
    take_source_import,
    takes_import_dir,
    user_create_with_password,
)

__all__ = [
    "AssignmentReadOnly",
    "ExportError",
    "GestureRow",
    "ImportOutcome",
    "LabelImportError",
    "LeaseLost",
    "MAX_IMPORT_RESUMES",
    "NextTake",
    "SegmentConflict",
    "SegmentData",
    "SegmentProblem",
    "SubmitProblems",
    "TakeLabels",
    "assignment_gold_start",
    "assignment_lease_check",
    "assignment_lease_renew",
    "assignment_next",
    "assignment_problems",
    "assignment_reassign",
    "assignment_release",
    "assignment_reopen",
    "assignment_submit",
    "eaf_export",
    "import_job_create",
    "import_job_execute",
    "import_jobs_recover",
    "keyword_occurrence",
    "labels_export",
    "labels_import",
    "labels_write",
    "lease_grant",
    "project_annotators_add",
    "project_get_or_create",
    "project_take_gold_set",
    "qualification_evaluate",
    "rater_join",
    "raters_invite",
    "read_gestures",
    "segment_content",
    "segment_delete",
    "segment_put",
    "slot_holders",
    "slots_taken",
    "take_import",
    "take_source_import",
    "takes_import_dir",
    "user_create_with_password",
    "via3_export",
    "via3_import",
    "write_gestures",
]
