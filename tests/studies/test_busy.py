"""Participant pages on a database locked past its timeout: 503 + Retry-After, never a 500, and
the same answers are taken once the lock is gone."""

from __future__ import annotations

import pytest
from django.test import Client
from django.urls import reverse

from studies.models import Rating
from tests.busy import assert_busy, short_timeout, sqlite_write_lock
from tests.studies.factories import start, to_trials, watched

pytestmark = pytest.mark.django_db(transaction=True)

__all__ = ["short_timeout"]  # a fixture, used by name


def test_participant_pages_on_a_locked_database_are_503_not_500(client, study, short_timeout):
    participant = start(client, study)
    to_trials(client, participant)
    token = participant.token
    trial_url = reverse("participate:trial", args=[token, 1])
    assert client.get(trial_url).status_code == 200
    trial = participant.trials.get(seq=1)
    watched(trial)
    played = reverse("participate:trial_played", args=[token, 1])
    seconds = {"play_seconds": trial.stimulus.duration}
    answers = {f"q_{q.key}": 4 for q in study.questions.filter(audio=not trial.muted)}

    with sqlite_write_lock():
        assert_busy(client.post(played, seconds, HTTP_ACCEPT="application/json"))
        page = client.post(trial_url, answers)
        assert_busy(page, json_body=False)
        assert b"Nothing was saved" in page.content
        newcomer = Client().get(reverse("studies:start", args=[study.slug]), {"PROLIFIC_PID": "P2"})
        assert_busy(newcomer, json_body=False)
        assert not Rating.objects.exists()
    assert client.post(played, seconds).status_code == 200
    assert client.post(trial_url, answers).status_code == 302
    assert Rating.objects.filter(trial=trial).count() == len(answers)
