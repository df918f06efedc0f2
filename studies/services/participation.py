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
from typing import NamedTuple

from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction
from django.db.models import QuerySet
from django.utils import timezone

from common.errors import DomainError
from common.leases import lease_renewal_due
from core_model.stats.playlists import Candidate, attention_positions, playlist_build
from studies.models import Participant, Question, Rating, Study, Trial
from studies.selectors import stimulus_load

# A clip counts as played through when the browser played this share of it.
PLAYED_FRACTION = 0.9
# A browser's played ranges can overlap the end by a few frames; a report beyond this is forged.
PLAYED_BEYOND_FRACTION = 1.05
PLAYED_BEYOND_S = 0.5
# How much sooner than PLAYED_FRACTION of the clip's length (by the server's clock, from the clip
# page's first serving) a play report may come: the page and the report travel in opposite ways.
PLAY_CLOCK_SLACK_S = 0.5


class StudyNotOpen(DomainError):
    """The study takes no new participants (draft or closed)."""

    status = 409

    def __init__(self, message: str = "") -> None:
        super().__init__("study_not_open", message)


class DuplicateParticipant(DomainError):
    """This external id (PROLIFIC_PID) already took part in the study."""

    status = 409

    def __init__(self, participant: Participant) -> None:
        message = "this participant id has already taken part in the study"
        super().__init__("duplicate_participant", message)
        self.participant = participant


class WrongStage(DomainError):
    """The participant is not at the stage this action belongs to."""

    status = 409

    def __init__(self, message: str = "") -> None:
        super().__init__("wrong_stage", message)


class RatingRefused(DomainError):
    """A rating that cannot be accepted (clip not played, value out of range, …)."""

    status = 409

    def __init__(self, message: str, *, code: str = "invalid", details: dict | None = None):
        super().__init__(code, message, details)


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


def _locked_trial(participant: Participant, seq: int, *, with_clip: bool = False) -> Trial:
    # The participant's trial found, read with its participant and locked in one statement:
    # both rows (not the study's or the clip's, which every participant shares).
    # Trial.DoesNotExist when the participant has no such trial.
    related = ("participant", "stimulus") if with_clip else ("participant",)
    trial = (
        Trial.objects.select_for_update(of=("self", "participant"))
        .select_related(*related)
        .get(participant_id=participant.pk, seq=seq)
    )
    # The study as the caller read it a moment ago: its settings are not the participant's to
    # change, and joining it again would cost more than the rest of the statement.
    trial.participant.study = participant.study
    return trial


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
    try:
        with transaction.atomic():
            # Under the study's lock: a study being closed takes no one after its close commits.
            study = Study.objects.select_for_update().get(pk=study.pk)
            if study.status != Study.Status.OPEN:
                raise StudyNotOpen(f"study {study.slug} is {study.get_status_display().lower()}")
            if not study.stimuli.exists():
                raise StudyNotOpen(f"study {study.slug} has no clips")
            if external_id and (existing := _participant_with(study, external_id)) is not None:
                raise DuplicateParticipant(existing)
            participant = Participant(
                study=study,
                external_id=external_id,
                external_study_id=external_study_id.strip()[:200],
                external_session_id=external_session_id.strip()[:200],
                user_agent=user_agent[:300],
            )
            _lease(participant, now)
            participant.save()
            return participant
    except IntegrityError:
        # The unique (study, external id) caught what the check above could not see. Starts are
        # serialised by the study's lock, so this is a safety net (a row written by hand, say).
        existing = _participant_with(study, external_id) if external_id else None
        if existing is None:
            raise
        raise DuplicateParticipant(existing) from None


def _participant_with(study: Study, external_id: str) -> Participant | None:
    try:
        return Participant.objects.get(study=study, external_id=external_id)
    except Participant.DoesNotExist:
        return None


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


def _rng_for(participant: Participant) -> random.Random:
    return random.Random(f"{participant.study_id}:{participant.token}")


def _question_parts(questions: list[tuple[bool, int]]) -> list[bool]:
    """Return, in question order, the sound settings of a clip's parts (muted = False)."""
    parts: list[bool] = []
    for audio, _ in questions:
        if audio not in parts:
            parts.append(audio)
    return parts or [True]


def playlist_assign(*, participant: Participant, now=None) -> list[Trial]:
    """Return the participant's trials, created on the first call from a balanced playlist."""
    now = now or timezone.now()
    # No savepoint: a failure here fails the caller's transaction too, and it costs two queries.
    with transaction.atomic(savepoint=False):
        existing = list(participant.trials.order_by("seq"))
        if existing:
            return existing
        study = participant.study
        # Read before the study's lock, which every arriving participant waits for: the clips
        # and the questions (which cannot change once anyone has started, services.question_add).
        # By segment, then method: the order the playlist draws from.
        stimuli = list(
            study.stimuli.order_by("source_segment", "method", "pk").values_list(
                "pk", "method", "source_segment"
            )
        )
        questions = list(study.questions.order_by("order", "pk").values_list("audio", "points"))
        # One playlist at a time per study, so two starts cannot both take the least-rated clips.
        Study.objects.select_for_update().filter(pk=study.pk).values_list("pk", flat=True).get()
        load = stimulus_load(study, now, stimulus_ids=[pk for pk, _, _ in stimuli])
        candidates = [
            Candidate(id=pk, method=method, segment=segment, count=load[pk])
            for pk, method, segment in stimuli
        ]
        rng = _rng_for(participant)
        picked = playlist_build(candidates, study.clips_per_participant, rng)
        clips: list[tuple[int, int | None]] = [(c.id, None) for c in picked]
        used = {c.segment for c in picked}
        spare = [pk for pk, _, segment in stimuli if segment not in used] or [
            pk for pk, _, _ in stimuli
        ]
        top = min((points for _, points in questions), default=5)
        for index in attention_positions(len(clips), study.attention_checks, rng):
            clips.insert(index, (rng.choice(spare), rng.randint(1, top)))
        parts = _question_parts(questions)
        trials = []
        seq = 1
        for position, (stimulus_id, expected) in enumerate(clips, start=1):
            for part, audio in enumerate(parts):
                trials.append(
                    Trial(
                        participant=participant,
                        seq=seq,
                        position=position,
                        part=part,
                        stimulus_id=stimulus_id,
                        muted=not audio,
                        is_attention=expected is not None,
                        expected_value=expected,
                    )
                )
                seq += 1
        return Trial.objects.bulk_create(trials)


# ---------------------------------------------------------------- trials


def _open_trials(participant: Participant) -> QuerySet[Trial]:
    # The trials not rated yet, in playing order: the first is the current one.
    return participant.trials.filter(rated_at__isnull=True).order_by("seq")


def participant_current_trial(participant: Participant) -> Trial | None:
    """Return the first trial the participant has not rated yet (None when all are rated)."""
    return _open_trials(participant).select_related("stimulus").first()


def participant_current_seq(participant: Participant) -> int | None:
    """Return the number of the participant's current trial (None when all are rated)."""
    return _open_trials(participant).values_list("seq", flat=True).first()


def trial_show(*, trial: Trial) -> Trial:
    """Return the trial with the time it was first shown recorded (reloads keep the first)."""
    now = timezone.now()
    if trial.shown_at is None:
        if Trial.objects.filter(pk=trial.pk, shown_at__isnull=True).update(shown_at=now):
            trial.shown_at = now
        else:
            trial.refresh_from_db(fields=["shown_at"])  # another tab showed it first
    participant = trial.participant
    if fields := _lease_extend(participant, now):
        participant.save(update_fields=fields)
    return trial


def trial_play_record(*, participant: Participant, seq: int, play_seconds: float) -> Trial:
    """Return the trial marked as played through; RatingRefused if the browser played too little.

    Trial.DoesNotExist when the participant has no trial with this number.
    """
    now = timezone.now()
    with transaction.atomic():
        trial = _locked_trial(participant, seq, with_clip=True)
        participant = trial.participant
        if participant.stage != Participant.Stage.TRIALS or trial.rated_at is not None:
            raise RatingRefused("this clip is no longer open", code="closed")
        duration = trial.stimulus.duration
        if not math.isfinite(play_seconds) or play_seconds < 0:
            raise ValueError(f"play_seconds must be a finite number ≥ 0, got {play_seconds!r}")
        if play_seconds < PLAYED_FRACTION * duration:
            raise RatingRefused(
                "the clip has not been played to the end",
                code="not_played",
                details={"play_seconds": play_seconds, "clip_seconds": duration},
            )
        if play_seconds > duration * PLAYED_BEYOND_FRACTION + PLAYED_BEYOND_S:
            raise RatingRefused(
                f"{play_seconds:.1f} s of playing is more than the clip holds ({duration:.1f} s)",
                code="implausible_play",
                details={"play_seconds": play_seconds, "clip_seconds": duration},
            )
        # The browser's word is checked against the server's clock: the clip page was first
        # served at shown_at, so the clip cannot have played through before shown_at + its length.
        since_shown = None if trial.shown_at is None else (now - trial.shown_at).total_seconds()
        if since_shown is None or since_shown < PLAYED_FRACTION * duration - PLAY_CLOCK_SLACK_S:
            served = (
                "its page was never served"
                if since_shown is None
                else f"its page was served {since_shown:.1f} s ago"
            )
            raise RatingRefused(
                f"the clip cannot have played to the end yet: it lasts {duration:.1f} s and {served}",
                code="too_soon",
                details={
                    "clip_seconds": duration,
                    "seconds_since_shown": None if since_shown is None else round(since_shown, 3),
                },
            )
        trial.play_count += 1
        if trial.played_at is None:
            trial.played_at = now
            trial.play_seconds = float(play_seconds)
            trial.play_wall_seconds = since_shown
        trial.save(update_fields=["play_count", "played_at", "play_seconds", "play_wall_seconds"])
        if fields := _lease_extend(participant, now):
            participant.save(update_fields=fields)
        return trial


def trial_questions(trial: Trial) -> list[Question]:
    """Return the questions asked on a trial: those whose sound setting matches its part."""
    return list(
        trial.participant.study.questions.filter(audio=not trial.muted).order_by("order", "pk")
    )


class RatingOutcome(NamedTuple):
    """What a rating leads to: the participant as saved, and the number of their next clip."""

    participant: Participant
    # The participant's next clip; None when they are done, or unknown after a double submit.
    next_seq: int | None


def trial_rate(
    *, participant: Participant, seq: int, values: Mapping[str, int | str]
) -> RatingOutcome:
    """Return the participant after rating a trial (on to the next, excluded or completed) and
    the number of their next clip.

    RatingRefused when the clip was not played through, an answer is missing or out of range,
    or the trial is not the participant's current one; Trial.DoesNotExist when they have no
    trial with this number. Rating an already rated trial again is answered with the
    participant unchanged (a double submit).
    """
    now = timezone.now()
    with transaction.atomic():
        trial = _locked_trial(participant, seq)
        participant = trial.participant
        if trial.rated_at is not None:
            return RatingOutcome(participant, None)
        if participant.stage != Participant.Stage.TRIALS:
            raise RatingRefused("this study is finished for you", code="closed")
        # The current clip is the first unrated one. One query says whether one comes before
        # this, whether any is left after it, and which is next.
        next_seq = (
            _open_trials(participant).exclude(pk=trial.pk).values_list("seq", flat=True).first()
        )
        if next_seq is not None and next_seq < trial.seq:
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
            next_seq = None
        elif next_seq is None:
            participant.status = Participant.Status.COMPLETED
            participant.stage = Participant.Stage.DONE
            participant.finished_at = now
            changed += ["status", "stage", "finished_at"]
        if changed:
            participant.save(update_fields=changed)
        return RatingOutcome(participant, next_seq)
