"""Database reads of the studies app: staff overviews, a participant's own trials, long tables."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime

from django.db.models import Count, F, Q, QuerySet
from django.utils import timezone

from studies.models import Participant, Rating, Stimulus, Study, Trial

METRIC_KEYS = ("srgr", "srgr_mean", "pck", "l1_diversity", "beat_align")


def studies_overview() -> QuerySet[Study]:
    """Return every study with its counts of questions, stimuli and participants by status."""
    by = lambda status: Count("participants", filter=Q(participants__status=status), distinct=True)  # noqa: E731
    return Study.objects.annotate(
        question_count=Count("questions", distinct=True),
        stimulus_count=Count("stimuli", distinct=True),
        participant_count=Count("participants", distinct=True),
        completed_count=by(Participant.Status.COMPLETED),
        active_count=by(Participant.Status.ACTIVE),
        excluded_count=by(Participant.Status.EXCLUDED),
    ).order_by("slug")


def study_participant_counts(study: Study) -> dict[str, int]:
    """Return the study's participants per status, and in total."""
    counts = dict(
        study.participants.values_list("status").annotate(n=Count("pk")).values_list("status", "n")
    )
    result = {status: counts.get(status, 0) for status in Participant.Status.values}
    result["total"] = sum(counts.values())
    return result


def study_stimuli(study: Study) -> list[Stimulus]:
    """Return the study's stimuli, each with `ratings` (rated clips) and `load` (rated or leased)."""
    load = stimulus_load(study)
    stimuli: list[Stimulus] = list(
        study.stimuli.select_related("take", "motion_take")
        .annotate(
            rated=Count(
                "trials",
                filter=Q(
                    trials__rated_at__isnull=False, trials__is_attention=False, trials__part=0
                ),
            )
        )
        .order_by("source_segment", "method")
    )
    for stimulus in stimuli:
        stimulus.load = load.get(stimulus.pk, 0)  # type: ignore[attr-defined]
    return list(stimuli)


def study_methods(study: Study) -> list[dict]:
    """Return per method label its kind(s), clip count and mean metrics."""
    groups: dict[str, list[Stimulus]] = {}
    for stimulus in study.stimuli.order_by("method"):
        groups.setdefault(stimulus.method, []).append(stimulus)
    rows = []
    for method, members in groups.items():
        row = {
            "method": method,
            "kinds": sorted({s.kind for s in members}),
            "clips": len(members),
        }
        for key in METRIC_KEYS:
            values = [s.metrics.get(key) for s in members if s.metrics.get(key) is not None]
            row[key] = sum(values) / len(values) if values else None
        rows.append(row)
    return rows


def participant_by_token(token: str) -> Participant | None:
    """Return the participant this token addresses (None for an unknown token)."""
    try:
        return Participant.objects.select_related("study").get(token=token)
    except Participant.DoesNotExist:
        return None


def participant_trial(participant: Participant, seq: int) -> Trial | None:
    """Return one of the participant's own trials by its number, or None."""
    try:
        return participant.trials.select_related("stimulus").get(seq=seq)
    except Trial.DoesNotExist:
        return None


def participant_progress(participant: Participant) -> dict:
    """Return {clips, rated_clips, parts}: clip count, clips fully rated, trials per position."""
    rows = participant.trials.values("position").annotate(
        open=Count("pk", filter=Q(rated_at__isnull=True)), parts=Count("pk")
    )
    return {
        "clips": len(rows),
        "rated_clips": sum(1 for r in rows if r["open"] == 0),
        "parts": {r["position"]: r["parts"] for r in rows},
    }


def participant_code(participant: Participant) -> str | None:
    """Return the code a finished participant gets (completion or screen-out), or None."""
    study = participant.study
    if participant.status == Participant.Status.COMPLETED:
        return study.completion_code
    if participant.status == Participant.Status.EXCLUDED and study.screened_out_code:
        return study.screened_out_code
    return None


def participant_finish_url(participant: Participant) -> str:
    """Return where a finished participant is sent: the study's redirect with their code, or ''."""
    code = participant_code(participant)
    if not participant.study.redirect_url or code is None:
        return ""
    return participant.study.redirect_url.replace("{code}", code)


def _seconds(later: datetime | None, earlier: datetime | None) -> float | None:
    if later is None or earlier is None:
        return None
    return round((later - earlier).total_seconds(), 3)


def participant_page_times(participant: Participant) -> dict[str, float | None]:
    """Return seconds spent on each page before the trials (server timestamps)."""
    return {
        "consent": _seconds(participant.consented_at, participant.started_at),
        "instructions": _seconds(participant.instructions_at, participant.consented_at),
        "demographics": _seconds(participant.demographics_at, participant.instructions_at),
        "total": _seconds(participant.finished_at, participant.started_at),
    }


@dataclass
class RatingRow:
    """One answer of the long table, with the context export and analysis need."""

    participant: Participant
    trial: Trial
    stimulus: Stimulus
    question_key: str
    value: int

    @property
    def trial_seconds(self) -> float | None:
        """Return seconds from the trial's first showing to its rating."""
        return _seconds(self.trial.rated_at, self.trial.shown_at)

    @property
    def fast_play(self) -> bool:
        """Return whether the play was reported sooner after the clip page was served than the
        clip lasts (server clock): seeking or a sped-up player, allowed but flagged."""
        return trial_fast_play(self.trial, self.stimulus)


def study_fast_plays(study: Study) -> dict[int, int]:
    """Return, per participant id, how many of their clips were fast plays (trial_fast_play)."""
    rows = (
        Trial.objects.filter(
            participant__study=study,
            play_wall_seconds__lt=F("stimulus__end") - F("stimulus__start"),
        )
        .values("participant_id")
        .annotate(n=Count("pk"))
    )
    return {row["participant_id"]: row["n"] for row in rows}


def fast_play_exclusion(study: Study, fast_plays: int) -> str:
    """Return why the study's timing rule excludes a participant with this many fast plays, or ''."""
    limit = study.max_fast_plays
    if limit is None or fast_plays <= limit:
        return ""
    return (
        f"{fast_plays} fast plays (clips reported played sooner than they last; more than {limit})"
    )


def trial_fast_play(trial: Trial, stimulus: Stimulus) -> bool:
    """Return whether a trial's play report came sooner after its page than the clip lasts."""
    wall = trial.play_wall_seconds
    return wall is not None and wall < stimulus.duration


def study_rating_rows(study: Study, *, include_attention: bool = True) -> list[RatingRow]:
    """Return every rating of the study, oldest participant first, in trial order."""
    ratings = (
        Rating.objects.filter(trial__participant__study=study)
        .select_related("trial__participant", "trial__stimulus__take", "question")
        .order_by("trial__participant__started_at", "trial__participant_id", "trial__seq")
    )
    if not include_attention:
        ratings = ratings.filter(trial__is_attention=False)
    return [
        RatingRow(
            participant=r.trial.participant,
            trial=r.trial,
            stimulus=r.trial.stimulus,
            question_key=r.question.key,
            value=r.value,
        )
        for r in ratings.order_by(
            "trial__participant__started_at",
            "trial__participant_id",
            "trial__seq",
            "question__order",
            "question_id",
        )
    ]


def study_attention_rows(study: Study) -> list[tuple[Participant, bool]]:
    """Return one (participant, passed) per rated attention clip of the study."""
    clips: dict[tuple[int, int], tuple[Participant, bool]] = {}
    trials = (
        Trial.objects.filter(
            participant__study=study, is_attention=True, attention_passed__isnull=False
        )
        .select_related("participant")
        .order_by("participant_id", "position", "part")
    )
    for trial in trials:
        key = (trial.participant_id, trial.position)
        passed = (
            clips[key][1] and trial.attention_passed if key in clips else trial.attention_passed
        )
        clips[key] = (trial.participant, bool(passed))
    return list(clips.values())


def metric_number(value) -> float:
    """Return a stored metric as a float (NaN for a missing one)."""
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def stimulus_load(
    study: Study, now=None, *, stimulus_ids: Iterable[int] | None = None
) -> dict[int, int]:
    """Return, per stimulus of the study, how many playlists rated it or hold it under a lease.

    stimulus_ids: the study's stimuli when the caller has them (spares reading them here).
    """
    now = now or timezone.now()
    if stimulus_ids is None:
        stimulus_ids = study.stimuli.values_list("pk", flat=True)
    rated = Q(rated_at__isnull=False) & ~Q(participant__status=Participant.Status.EXCLUDED)
    leased = Q(
        rated_at__isnull=True,
        participant__status=Participant.Status.ACTIVE,
        participant__leased_until__gt=now,
    )
    # From the trials of the study's participants, grouped by clip: one join, not one per clip.
    # It runs under the study's lock at every arrival, so it must stay cheap as playlists grow.
    counted = (
        Trial.objects.filter(participant__study=study, is_attention=False, part=0)
        .filter(rated | leased)
        .values_list("stimulus_id")
        .annotate(load=Count("pk"))
    )
    load = dict.fromkeys(stimulus_ids, 0)
    load.update(counted)
    return load
