"""A participant's playback report and ratings lock their own rows, not the study or the clip.

Every participant of a study shares the study row and many share each clip (stimulus): a lock
on either (PostgreSQL's `FOR UPDATE` with `select_related`) made all of them wait in turn.
"""

from __future__ import annotations

import pytest
from django.db import transaction
from django.test import Client

from studies.services.participation import participant_current_trial, trial_play_record, trial_rate
from tests.locks import postgres_only, rows_locked
from tests.studies.factories import start, to_trials, watched

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def current(study):
    postgres_only()
    client = Client()
    participant = start(client, study)
    to_trials(client, participant)
    participant.refresh_from_db()
    trial = participant_current_trial(participant)
    watched(trial)
    return participant, trial


def test_a_playback_report_locks_the_participant_and_the_trial_only(current):
    participant, trial = current
    with transaction.atomic():
        trial_play_record(
            participant=participant, seq=trial.seq, play_seconds=trial.stimulus.duration
        )
        locked = rows_locked(participant, trial, participant.study, trial.stimulus)
    assert locked == {participant, trial}


def test_a_rating_locks_the_participant_and_the_trial_only(current):
    participant, trial = current
    trial_play_record(participant=participant, seq=trial.seq, play_seconds=trial.stimulus.duration)
    values = {q.key: 4 for q in participant.study.questions.filter(audio=not trial.muted)}
    if trial.is_attention:
        values = dict.fromkeys(values, trial.expected_value)
    with transaction.atomic():
        trial_rate(participant=participant, seq=trial.seq, values=values)
        locked = rows_locked(participant, trial, participant.study, trial.stimulus)
    assert participant in locked and trial in locked
    assert participant.study not in locked and trial.stimulus not in locked
