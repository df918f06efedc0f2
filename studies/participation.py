"""Database writes of the participant flow: start, consent, demographics, playlists, ratings.

Stages run consent → instructions → demographics → trials → done; each write checks that the
participant is at the stage it belongs to, so a reload, a double submit or a URL typed by hand
can neither skip a stage nor change an answer already given.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from datetime import timedelta

from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction
from django.db.models import Count, Q
from django.utils import timezone

from annotator.leases import lease_renewal_due
from studies.models import Participant, Question, Rating, Stimulus, Study, Trial
from studies.playlists import Candidate, attention_positions, playlist_build

# A clip counts as played through when the browser played this share of it.
PLAYED_FRACTION = 0.9


class StudyNotOpen(Exception):
    """The study takes no new participants (draft or closed)."""


class DuplicateParticipant(Exception):
    """This external id (PROLIFIC_PID) already took part in the study."""

    def __init__(self, participant: Participant) -> None:
        super().__init__("this participant id has already taken part in the study")
        self.participant = participant


class WrongStage(Exception):
    """The participant is not at the stage this action belongs to."""


class RatingRefused(Exception):
    """A rating that cannot be accepted (clip not played, value out of range, …)."""

    def __init__(self, message: str, *, code: str = "invalid", details: dict | None = None):
        super().__init__(message)
        self.code = code
        self.details = details or {}


def _lease(participant: Participant, now) -> None:
    participant.leased_until = now + timedelta(minutes=participant.study.lease_minutes)
    participant.last_seen_at = now


def _lease_extend(participant: Participant, now) -> list[str]:
    # The fields to save: none within a minute of the last extension (lease_renewal_due).
    due = lease_renewal_due(
        leased_until=participant.leased_until, minutes=participant.study.lease_minutes, now=now
    )
    if not due:
        return []
    _lease(participant, now)
    return ["leased_until", "last_seen_at"]


def _locked_trial(trial: Trial, *, with_clip: bool = False) -> Trial:
    # The trial and its participant in one statement, both rows locked (not the study's or the
    # clip's, which every participant shares).
    related = ("participant__study", "stimulus") if with_clip else ("participant__study",)
    return (
        Trial.objects.select_for_update(of=("self", "participant"))
        .select_related(*related)
        .get(pk=trial.pk)
    )


def _locked(participant: Participant) -> Participant:
    return (
        Participant.objects.select_for_update(of=("self",))
        .select_related("study")
        .get(pk=participant.pk)
    )


def participant_start(
    *,
    study: Study,
    external_id: str = "",
    external_study_id: str = "",
    external_session_id: str = "",
    user_agent: str = "",
) -> Participant:
    """Return a new participant of an open study; DuplicateParticipant for a known external id."""
    external_id = external_id.strip()[:200]
    now = timezone.now()
    with transaction.atomic():
        study = Study.objects.select_for_update().get(pk=study.pk)
        if study.status != Study.Status.OPEN:
            raise StudyNotOpen(f"study {study.slug} is {study.get_status_display().lower()}")
        if not study.stimuli.exists():
            raise StudyNotOpen(f"study {study.slug} has no clips")
        if external_id:
            existing = Participant.objects.filter(study=study, external_id=external_id).first()
            if existing is not None:
                raise DuplicateParticipant(existing)
        participant = Participant(
            study=study,
            external_id=external_id,
            external_study_id=external_study_id.strip()[:200],
            external_session_id=external_session_id.strip()[:200],
            user_agent=user_agent[:300],
        )
        _lease(participant, now)
        try:
            with transaction.atomic():
                participant.save()
        except IntegrityError:
            raise DuplicateParticipant(
                Participant.objects.get(study=study, external_id=external_id)
            ) from None
        return participant


def participant_consent(*, participant: Participant, agree: bool) -> Participant:
    """Return the participant past consent (or declined, which ends their participation)."""
    now = timezone.now()
    with transaction.atomic():
        participant = _locked(participant)
        if participant.stage != Participant.Stage.CONSENT:
            return participant
        participant.consented_at = now
        if agree:
            participant.stage = Participant.Stage.INSTRUCTIONS
        else:
            participant.stage = Participant.Stage.DONE
            participant.status = Participant.Status.DECLINED
            participant.finished_at = now
        _lease(participant, now)
        participant.save()
        return participant


def participant_instructions_done(*, participant: Participant) -> Participant:
    """Return the participant moved from the instructions to the demographics page."""
    now = timezone.now()
    with transaction.atomic():
        participant = _locked(participant)
        if participant.stage == Participant.Stage.INSTRUCTIONS:
            participant.stage = Participant.Stage.DEMOGRAPHICS
            participant.instructions_at = now
            _lease(participant, now)
            participant.save()
        return participant


def participant_demographics_submit(
    *, participant: Participant, age_range: str, gender: str, first_language: str
) -> Participant:
    """Return the participant with their answers stored and their playlist assigned."""
    if age_range not in Participant.AgeRange.values:
        raise ValidationError({"age_range": "choose an age range"})
    if gender not in Participant.Gender.values:
        raise ValidationError({"gender": "choose an answer"})
    first_language = first_language.strip()
    if not first_language or len(first_language) > 100:
        raise ValidationError({"first_language": "name your first language (up to 100 letters)"})
    now = timezone.now()
    with transaction.atomic():
        participant = _locked(participant)
        if participant.stage != Participant.Stage.DEMOGRAPHICS:
            return participant
        participant.age_range = age_range
        participant.gender = gender
        participant.first_language = first_language
        participant.demographics_at = now
        participant.stage = Participant.Stage.TRIALS
        _lease(participant, now)
        participant.save()
        playlist_assign(participant=participant, now=now)
        return participant


# ---------------------------------------------------------------- playlists


def stimulus_load(study: Study, now=None) -> dict[int, int]:
    """Return, per stimulus of the study, how many playlists rated it or hold it under a lease."""
    now = now or timezone.now()
    rated = Q(trials__rated_at__isnull=False) & ~Q(
        trials__participant__status=Participant.Status.EXCLUDED
    )
    leased = (
        Q(trials__rated_at__isnull=True)
        & Q(trials__participant__status=Participant.Status.ACTIVE)
        & Q(trials__participant__leased_until__gt=now)
    )
    counted = Q(trials__is_attention=False, trials__part=0) & (rated | leased)
    rows = study.stimuli.annotate(load=Count("trials", filter=counted)).values_list("pk", "load")
    return dict(rows)


def _rng_for(participant: Participant) -> random.Random:
    return random.Random(f"{participant.study_id}:{participant.token}")


def _question_parts(study: Study) -> list[bool]:
    """Return, in question order, the sound settings of a clip's parts (muted = False)."""
    parts: list[bool] = []
    for question in study.questions.order_by("order", "pk"):
        if question.audio not in parts:
            parts.append(question.audio)
    return parts or [True]


def playlist_assign(*, participant: Participant, now=None) -> list[Trial]:
    """Return the participant's trials, created on the first call from a balanced playlist."""
    now = now or timezone.now()
    with transaction.atomic():
        existing = list(participant.trials.order_by("seq"))
        if existing:
            return existing
        # One playlist at a time per study, so two starts cannot both take the least-rated clips.
        study = Study.objects.select_for_update().get(pk=participant.study_id)
        load = stimulus_load(study, now)
        stimuli = list(study.stimuli.all())
        candidates = [
            Candidate(id=s.pk, method=s.method, segment=s.source_segment, count=load.get(s.pk, 0))
            for s in stimuli
        ]
        rng = _rng_for(participant)
        picked = playlist_build(candidates, study.clips_per_participant, rng)
        by_id = {s.pk: s for s in stimuli}
        clips: list[tuple[Stimulus, int | None]] = [(by_id[c.id], None) for c in picked]
        used = {c.segment for c in picked}
        spare = [s for s in stimuli if s.source_segment not in used] or stimuli
        top = study.min_points
        for index in attention_positions(len(clips), study.attention_checks, rng):
            clips.insert(index, (rng.choice(spare), rng.randint(1, top)))
        parts = _question_parts(study)
        trials = []
        seq = 1
        for position, (stimulus, expected) in enumerate(clips, start=1):
            for part, audio in enumerate(parts):
                trials.append(
                    Trial(
                        participant=participant,
                        seq=seq,
                        position=position,
                        part=part,
                        stimulus=stimulus,
                        muted=not audio,
                        is_attention=expected is not None,
                        expected_value=expected,
                    )
                )
                seq += 1
        Trial.objects.bulk_create(trials)
        return list(participant.trials.order_by("seq"))


# ---------------------------------------------------------------- trials


def participant_current_trial(participant: Participant) -> Trial | None:
    """Return the first trial the participant has not rated yet (None when all are rated)."""
    return (
        participant.trials.filter(rated_at__isnull=True)
        .select_related("stimulus")
        .order_by("seq")
        .first()
    )


def participant_current_seq(participant: Participant) -> int | None:
    """Return the number of the participant's current trial (None when all are rated)."""
    return (
        participant.trials.filter(rated_at__isnull=True)
        .order_by("seq")
        .values_list("seq", flat=True)
        .first()
    )


def trial_show(*, trial: Trial) -> Trial:
    """Return the trial with the time it was first shown recorded (reloads keep the first)."""
    now = timezone.now()
    if trial.shown_at is None:
        Trial.objects.filter(pk=trial.pk, shown_at__isnull=True).update(shown_at=now)
        trial.refresh_from_db(fields=["shown_at"])
    participant = trial.participant
    if fields := _lease_extend(participant, now):
        participant.save(update_fields=fields)
    return trial


def trial_play_record(*, trial: Trial, play_seconds: float) -> Trial:
    """Return the trial marked as played through; RatingRefused if the browser played too little."""
    now = timezone.now()
    with transaction.atomic():
        trial = _locked_trial(trial, with_clip=True)
        participant = trial.participant
        if participant.stage != Participant.Stage.TRIALS or trial.rated_at is not None:
            raise RatingRefused("this clip is no longer open", code="closed")
        duration = trial.stimulus.duration
        if not math.isfinite(play_seconds) or play_seconds < PLAYED_FRACTION * duration:
            raise RatingRefused(
                "the clip has not been played to the end",
                code="not_played",
                details={"play_seconds": play_seconds, "clip_seconds": duration},
            )
        trial.play_count += 1
        if trial.played_at is None:
            trial.played_at = now
            trial.play_seconds = float(play_seconds)
            shown = trial.shown_at or now
            trial.play_wall_seconds = (now - shown).total_seconds()
        trial.save(update_fields=["play_count", "played_at", "play_seconds", "play_wall_seconds"])
        if fields := _lease_extend(participant, now):
            participant.save(update_fields=fields)
        return trial


def trial_questions(trial: Trial) -> list[Question]:
    """Return the questions asked on a trial: those whose sound setting matches its part."""
    return list(trial.participant.study.questions.filter(audio=not trial.muted))


def trial_rate(*, trial: Trial, values: Mapping[str, int | str]) -> Participant:
    """Return the participant after rating a trial: on to the next, excluded or completed.

    RatingRefused when the clip was not played through, an answer is missing or out of range,
    or the trial is not the participant's current one. Rating an already rated trial again is
    answered with the participant unchanged (a double submit).
    """
    now = timezone.now()
    with transaction.atomic():
        trial = _locked_trial(trial)
        participant = trial.participant
        if trial.rated_at is not None:
            return participant
        if participant.stage != Participant.Stage.TRIALS:
            raise RatingRefused("this study is finished for you", code="closed")
        # The current clip is the first unrated one: is there one before this?
        if participant.trials.filter(rated_at__isnull=True, seq__lt=trial.seq).exists():
            raise RatingRefused("this is not your current clip", code="not_current")
        if trial.played_at is None:
            raise RatingRefused(
                "please play the clip to the end before rating it", code="not_played"
            )
        questions = trial_questions(trial)
        answers: dict[int, int] = {}
        problems: dict[str, str] = {}
        for question in questions:
            raw = values.get(question.key)
            try:
                value = int(raw)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                problems[question.key] = "please choose an answer"
                continue
            if not 1 <= value <= question.points:
                problems[question.key] = f"choose a value from 1 to {question.points}"
                continue
            answers[question.pk] = value
        if problems:
            raise RatingRefused("some answers are missing", code="incomplete", details=problems)
        Rating.objects.bulk_create(
            Rating(trial=trial, question_id=qid, value=value) for qid, value in answers.items()
        )
        trial.rated_at = now
        update = ["rated_at"]
        failures = participant.attention_failures
        if trial.is_attention:
            trial.attention_passed = all(v == trial.expected_value for v in answers.values())
            update.append("attention_passed")
            clip_failed_before = participant.trials.filter(
                position=trial.position, attention_passed=False
            ).exists()
            if not trial.attention_passed and not clip_failed_before:
                participant.attention_failures += 1
        trial.save(update_fields=update)
        # Only what changed is written: most ratings change nothing on the participant row.
        changed = ["attention_failures"] if participant.attention_failures != failures else []
        changed += _lease_extend(participant, now)
        study = participant.study
        if participant.attention_failures >= study.max_attention_failures:
            participant.status = Participant.Status.EXCLUDED
            participant.stage = Participant.Stage.DONE
            participant.finished_at = now
            participant.exclusion_reason = (
                f"failed {participant.attention_failures} attention checks "
                f"(excluded at {study.max_attention_failures})"
            )
            changed += ["status", "stage", "finished_at", "exclusion_reason"]
        elif not participant.trials.filter(rated_at__isnull=True).exists():
            participant.status = Participant.Status.COMPLETED
            participant.stage = Participant.Stage.DONE
            participant.finished_at = now
            changed += ["status", "stage", "finished_at"]
        if changed:
            participant.save(update_fields=changed)
        return participant
