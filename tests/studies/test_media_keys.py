"""A clip page's media URLs carry signed keys: served without a query, only for their own URL."""

from __future__ import annotations

import pytest

from studies import media_keys

pytestmark = pytest.mark.django_db


def _body(response) -> bytes:
    return b"".join(response.streaming_content)


def test_keyed_urls_serve_the_clip_files_without_a_query(clip_page, django_assert_num_queries):
    client, _, trial, _, _, config = clip_page
    for kind, field in (("audio", "audio"), ("motion", "playback_motion")):
        assert "?key=" in config[kind]
        with django_assert_num_queries(0):
            response = client.get(config[kind])
        assert response.status_code == 200
        with getattr(trial.stimulus, field).open("rb") as stored:
            assert _body(response) == stored.read()


def test_a_key_is_refused_on_another_url_and_when_altered_or_expired(
    clip_page, monkeypatch, django_assert_num_queries
):
    client, participant, trial, _, _, config = clip_page
    key = config["audio"].split("?key=", 1)[1]
    motion = config["motion"].split("?", 1)[0]
    # The audio key on the motion URL: checked the ordinary way (participant, trial), and the
    # motion file is what comes back, not the audio the key names.
    with django_assert_num_queries(2):
        response = client.get(f"{motion}?key={key}")
    assert response.status_code == 200
    with trial.stimulus.playback_motion.open("rb") as stored:
        assert _body(response) == stored.read()
    # Another token: no such participant, so nothing is served.
    other = config["audio"].replace(participant.token, "x" * len(participant.token))
    assert client.get(other).status_code == 404
    assert (
        media_keys.media_key_read(
            key[:-2] + ("AA" if not key.endswith("AA") else "BB"),
            token=participant.token,
            seq=trial.seq,
            kind="audio",
        )
        is None
    )
    monkeypatch.setattr(media_keys, "MEDIA_KEY_MAX_AGE", -1)
    with django_assert_num_queries(2):  # expired: checked the ordinary way
        assert client.get(config["audio"]).status_code == 200
