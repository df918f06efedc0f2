"""A participant's clip requests stay within their query budgets (every clip asks for all of them)."""

from __future__ import annotations

import json
import re

import pytest
from django.test import Client

from tests.studies.factories import start, to_trials

pytestmark = pytest.mark.django_db


@pytest.fixture
def clip(study):
    client = Client()
    participant = start(client, study)
    to_trials(client, participant)
    path = client.get(f"/s/{participant.token}/", follow=True).redirect_chain[-1][0]
    assert client.get(path).status_code == 200  # first shown: recorded once, not measured
    return client, path


def _config(html: bytes) -> dict:
    found = re.search(rb'id="trial-config" type="application/json">(.*?)</script>', html, re.S)
    return json.loads(found.group(1))


def test_a_clip_page_its_media_playback_and_rating_stay_within_budget(
    clip, django_assert_max_num_queries
):
    client, path = clip
    # participant, current trial with its clip, questions, progress
    with django_assert_max_num_queries(4):
        page = client.get(path)
    assert page.status_code == 200
    config = _config(page.content)
    for kind in ("audio", "motion", "skeleton"):
        with django_assert_max_num_queries(2):  # participant, trial with its clip
            media = client.get(config[kind])
        assert media.status_code in (200, 206), kind
    # participant, trial, BEGIN, trial + participant locked, the write, COMMIT
    with django_assert_max_num_queries(6):
        played = client.post(config["played_url"], {"play_seconds": config["duration"]})
    assert played.status_code == 200, played.content
    names = dict.fromkeys(re.findall(rb'name="(q_[^"]+)"', page.content))
    expected = re.search(rb"please select <strong>(\d+)</strong>", page.content)
    answers = {n.decode(): int(expected.group(1)) if expected else 3 for n in names}
    # participant, current trial, BEGIN, locks, an earlier open clip?, questions, the ratings,
    # the trial, any clip left?, COMMIT, the next clip's number
    with django_assert_max_num_queries(11):
        rated = client.post(path, answers)
    assert rated.status_code == 302 and rated["Location"] != path
