"""The studies app's reads; the reports (report.py, planning.py, export.py) build on them."""

from __future__ import annotations

from studies.selectors.studies import (
    RatingRow,
    fast_play_exclusion,
    metric_number,
    participant_by_token,
    participant_code,
    participant_finish_url,
    participant_page_times,
    participant_progress,
    participant_trial,
    stimulus_load,
    studies_overview,
    study_attention_rows,
    study_fast_plays,
    study_methods,
    study_participant_counts,
    study_rating_rows,
    study_stimuli,
    trial_fast_play,
)

__all__ = [
    "RatingRow",
    "fast_play_exclusion",
    "metric_number",
    "participant_by_token",
    "participant_code",
    "participant_finish_url",
    "participant_page_times",
    "participant_progress",
    "participant_trial",
    "stimulus_load",
    "studies_overview",
    "study_attention_rows",
    "study_fast_plays",
    "study_methods",
    "study_participant_counts",
    "study_rating_rows",
    "study_stimuli",
    "trial_fast_play",
]
