"""Builders for study tests, going through the real services."""

from __future__ import annotations

import re
from datetime import timedelta

from django.test import Client
from django.urls import reverse
from django.utils import timezone

from studies.models import Participant, Study, Trial
from studies.services import (
    question_add,
    stimuli_add_baselines,
    study_create,
    study_open,
)

WINDOWS = ((0.5, 2.5), (3.0, 5.0))
METHODS = ("ground_truth", "noisy", "mean_pose")


def make_study(
    label_project,
    *,
    slug: str = "s1",
    methods=METHODS,
    windows=WINDOWS,
    clips: int = 3,
    attention_checks: int = 2,
    questions=(("quality", True),),
    open_it: bool = True,
    **fields,
) -> Study:
    """Return a study of every (take, window, method) with the given questions, opened."""
    study = study_create(
        slug=slug,
        title="Test study",
        clips_per_participant=clips,
        attention_checks=attention_checks,
        label_project=label_project,
        **fields,
    )
    for key, audio in questions:
        question_add(
            study=study, key=key, prompt=f"Rate the {key}", anchors=("bad", "good"), audio=audio
        )
    for take in label_project.takes.order_by("stem"):
        stimuli_add_baselines(study=study, take=take, windows=windows, kinds=methods)
    if open_it:
        study_open(study=study)
    return study


def start(client: Client, study: Study, pid: str = "PID1", **params) -> Participant:
    """Return a participant started through the start link (following it to /s/<token>/)."""
    query = {"PROLIFIC_PID": pid, "STUDY_ID": "ST", "SESSION_ID": "SE", **params}
    response = client.get(reverse("studies:start", args=[study.slug]), query)
    assert response.status_code == 302, response.content
    token = re.match(r"^/s/([^/]+)/$", response["Location"]).group(1)
    return Participant.objects.get(token=token)


def to_trials(client: Client, participant: Participant) -> None:
    """Walk a started participant through consent, instructions and demographics."""
    t = participant.token
    assert (
        client.post(reverse("participate:consent", args=[t]), {"consent": "yes"}).status_code == 302
    )
    assert client.post(reverse("participate:instructions", args=[t])).status_code == 302
    response = client.post(
        reverse("participate:demographics", args=[t]),
        {"age_range": "25-34", "gender": "woman", "first_language": "English"},
    )
    assert response.status_code == 302, response.content


def watched(trial) -> None:
    """Move the trial's first showing back by its clip's length, as if it had played meanwhile
    (the server refuses a play reported sooner than the clip could have played)."""
    shown = timezone.now() - timedelta(seconds=trial.stimulus.duration + 1)
    Trial.objects.filter(pk=trial.pk).update(shown_at=shown)


def play_and_rate(client: Client, participant: Participant, value=None):
    """Play and rate the participant's current trial (the expected value on attention clips)."""
    participant.refresh_from_db()
    trial = participant.trials.filter(rated_at__isnull=True).order_by("seq").first()
    t = participant.token
    client.get(reverse("participate:trial", args=[t, trial.seq]))
    watched(trial)
    played = client.post(
        reverse("participate:trial_played", args=[t, trial.seq]),
        {"play_seconds": trial.stimulus.duration},
    )
    assert played.status_code == 200, played.content
    if value is None:
        value = trial.expected_value if trial.is_attention else 4
    answers = {
        f"q_{q.key}": value for q in participant.study.questions.filter(audio=not trial.muted)
    }
    response = client.post(reverse("participate:trial", args=[t, trial.seq]), answers)
    assert response.status_code == 302, response.content
    return trial
