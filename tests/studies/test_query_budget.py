"""A participant's clip requests stay within their query budgets (every clip asks for all of them)."""

from __future__ import annotations

import re

import pytest

pytestmark = pytest.mark.django_db


def test_a_clip_page_its_media_playback_and_rating_stay_within_budget(
    clip_page, django_assert_max_num_queries
):
    client, _, _, path, _, config = clip_page
    # participant, current trial with its clip, questions, progress
    with django_assert_max_num_queries(4):
        page = client.get(path)
    assert page.status_code == 200
    for kind in ("audio", "motion", "skeleton"):
        with django_assert_max_num_queries(0):  # keyed URLs (studies/media_keys.py)
            media = client.get(config[kind])
        assert media.status_code == 200, kind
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
