"""The study's ratings as CSV in long format: one row per rating, with times and exclusion.

SRGR comes in two columns: `srgr_per_clip` (÷ the clip's mean semantic score, blank when its
window has none) and `srgr_beat` (÷ 0.165, BEAT's constant), as the analysis shows them.
`excluded` is 1 for a participant the study excluded (attention checks) or the study's rule on
fast plays excludes from the analysis (`max_fast_plays`); `exclusion_reason` says which.
"""

from __future__ import annotations

from typing import TextIO

from common.spreadsheet import csv_writer
from studies.models import Participant, Study
from studies.report import participant_label
from studies.selectors import fast_play_exclusion, study_fast_plays, study_rating_rows

COLUMNS = (
    "participant",
    "stimulus",
    "method",
    "question",
    "value",
    "kind",
    "take",
    "start",
    "end",
    "source_segment",
    "trial",
    "clip_position",
    "part",
    "muted",
    "attention_check",
    "expected_value",
    "attention_passed",
    "participant_status",
    "excluded",
    "exclusion_reason",
    "attention_failures",
    "external_id",
    "external_session_id",
    "age_range",
    "gender",
    "first_language",
    "shown_at",
    "played_at",
    "rated_at",
    "trial_seconds",
    "play_seconds",
    "play_wall_seconds",
    "fast_play",
    "srgr_per_clip",
    "srgr_beat",
    "pck",
    "l1_diversity",
    "beat_align",
)


def _time(value) -> str:
    return value.isoformat() if value is not None else ""


def _blank(value) -> object:
    return "" if value is None else value


def study_export_csv(study: Study, out: TextIO) -> int:
    """Write the study's ratings (attention clips flagged) as CSV to out; return the row count."""
    writer = csv_writer(out)
    writer.writerow(COLUMNS)
    count = 0
    fast = study_fast_plays(study)
    for row in study_rating_rows(study):
        p, t, s = row.participant, row.trial, row.stimulus
        # Excluded in the study (attention checks), or by the analysis' rule on fast plays.
        reasons = [p.exclusion_reason] if p.status == Participant.Status.EXCLUDED else []
        if timing := fast_play_exclusion(study, fast.get(p.pk, 0)):
            reasons.append(timing)
        writer.writerow(
            [
                participant_label(p),
                s.pk,
                s.method,
                row.question_key,
                row.value,
                s.kind,
                s.take.stem,
                f"{s.start:.3f}",
                f"{s.end:.3f}",
                s.source_segment,
                t.seq,
                t.position,
                t.part,
                int(t.muted),
                int(t.is_attention),
                _blank(t.expected_value),
                "" if t.attention_passed is None else int(t.attention_passed),
                p.status,
                int(bool(reasons)),
                "; ".join(r for r in reasons if r),
                p.attention_failures,
                p.external_id,
                p.external_session_id,
                p.age_range,
                p.gender,
                p.first_language,
                _time(t.shown_at),
                _time(t.played_at),
                _time(t.rated_at),
                _blank(row.trial_seconds),
                _blank(t.play_seconds),
                _blank(t.play_wall_seconds),
                int(row.fast_play),
                _blank(s.metrics.get("srgr_mean")),
                _blank(s.metrics.get("srgr")),
                _blank(s.metrics.get("pck")),
                _blank(s.metrics.get("l1_diversity")),
                _blank(s.metrics.get("beat_align")),
            ]
        )
        count += 1
    return count
