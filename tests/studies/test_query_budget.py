"""A participant's clip requests stay within their query budgets (every clip asks for all of them)."""

from __future__ import annotations

import re

import pytest
from django.test import Client
from django.urls import reverse

from tests.studies.factories import start, watched

pytestmark = pytest.mark.django_db


def test_the_about_you_answers_draw_the_playlist_within_budget(
    study, django_assert_max_num_queries
):
    # Every arriving participant's playlist is drawn under the study's lock, one at a time.
    client = Client()
    participant = start(client, study)
    token = participant.token
    client.post(reverse("participate:consent", args=[token]), {"consent": "yes"})
    client.post(reverse("participate:instructions", args=[token]))
    # participant, BEGIN, participant locked, its answers, no playlist yet?, the clips, the
    # questions, the study locked, the clips' load, the trials, COMMIT, the first clip's number
    with django_assert_max_num_queries(12):
        answered = client.post(
            reverse("participate:demographics", args=[token]),
            {"age_range": "25-34", "gender": "woman", "first_language": "English"},
        )
    assert answered["Location"] == reverse("participate:trial", args=[token, 1])
    assert participant.trials.count() == 5


def test_a_clip_page_its_media_playback_and_rating_stay_within_budget(
    clip_page, django_assert_max_num_queries
):
    client, _, trial, path, _, config = clip_page
    # participant, current trial with its clip, questions, progress
    with django_assert_max_num_queries(4):
        page = client.get(path)
    assert page.status_code == 200
    for kind in ("audio", "motion", "skeleton"):
        with django_assert_max_num_queries(0):  # keyed URLs (studies/media_keys.py)
            media = client.get(config[kind])
        assert media.status_code == 200, kind
    watched(trial)
    # participant, BEGIN, the trial found and locked with its participant, the write, COMMIT
    with django_assert_max_num_queries(5):
        played = client.post(config["played_url"], {"play_seconds": config["duration"]})
    assert played.status_code == 200, played.content
    names = dict.fromkeys(re.findall(rb'name="(q_[^"]+)"', page.content))
    expected = re.search(rb"please select <strong>(\d+)</strong>", page.content)
    answers = {n.decode(): int(expected.group(1)) if expected else 3 for n in names}
    # participant, BEGIN, the trial found and locked with its participant, the first other open
    # clip (one before this? any left? the next), questions, the ratings, the trial, COMMIT
    with django_assert_max_num_queries(8):
        rated = client.post(path, answers)
    assert rated.status_code == 302 and rated["Location"] != path
    # The next clip's first showing adds the time it was shown (one UPDATE, not read back).
    with django_assert_max_num_queries(5):
        following = client.get(rated["Location"])
    assert following.status_code == 200
    assert following.context["trial"].shown_at is not None
