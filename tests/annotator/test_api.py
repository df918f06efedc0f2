"""The JSON API: segments with client UUIDs, versions, idempotent PUT, 409, submit, envelope."""

from __future__ import annotations

import json
import uuid

import pytest
from django.test import Client
from django.urls import reverse

from annotator.models import Segment
from annotator.services.assignments import assignment_next
from core_model.formats import label_vocabulary
from tests.annotator.factories import make_rater

pytestmark = pytest.mark.django_db


def _put(client, assignment, segment_id, **body):
    return client.put(
        f"/api/assignments/{assignment.pk}/segments/{segment_id}",
        data=json.dumps(body),
        content_type="application/json",
    )


def _segment(start=1.0, end=2.0, base_version=0, **extra):
    return {"base_version": base_version, "start": start, "end": end, "level": 3, **extra}


def test_assignment_detail_has_words_media_labels(working_rater):
    _, _, assignment, client = working_rater
    response = client.get(f"/api/assignments/{assignment.pk}")
    assert response.status_code == 200
    body = response.json()
    assert body["take"]["stem"] == assignment.take.stem
    assert body["take"]["fps"] == pytest.approx(120.0, rel=1e-6)
    assert len(body["words"]) == assignment.take.words.count() > 0
    assert body["labels"]["levels"][10]["label"] == "10_metaphoric_h"
    assert body["labels"]["levels"][6] == {
        "level": 6,
        "label": "06_iconic_m",
        "type": "iconic",
        "intensity": "mid",
    }
    assert body["labels"]["emotions"][0]["name"] == "neutral"
    assert body["labels"]["graded_types"] == ["deictic", "iconic", "metaphoric"]
    assert body["labels"]["intensities"] == ["low", "mid", "high"]
    assert body["labels"] == label_vocabulary()
    media = body["take"]["media"]
    for key in ("audio", "playback_motion", "playback_skeleton", "peaks"):
        assert client.get(media[key]).status_code == 200
    peaks = b"".join(client.get(media["peaks"]).streaming_content)
    document = json.loads(peaks)
    assert document["sample_rate"] == 100
    assert len(document["peaks"]) == pytest.approx(assignment.take.duration * 100, abs=1)


def test_put_creates_then_updates_with_versions(working_rater):
    _, _, assignment, client = working_rater
    segment_id = uuid.uuid4()
    created = _put(client, assignment, segment_id, **_segment(keywords=[0]))
    assert created.status_code == 200, created.json()
    assert created.json()["version"] == 1 and created.json()["keywords"] == [0]
    updated = _put(client, assignment, segment_id, **_segment(end=2.5, base_version=1))
    assert updated.json()["version"] == 2 and updated.json()["end"] == 2.5
    stored = Segment.objects.get(pk=segment_id)
    assert (stored.version, stored.end, stored.level) == (2, 2.5, 3)


def test_repeated_put_is_idempotent(working_rater):
    _, _, assignment, client = working_rater
    segment_id = uuid.uuid4()
    first = _put(client, assignment, segment_id, **_segment())
    again = _put(client, assignment, segment_id, **_segment())
    assert first.status_code == again.status_code == 200
    assert again.json()["version"] == 1
    assert Segment.objects.count() == 1


def test_stale_write_is_refused_with_409_and_the_current_segment(working_rater):
    _, _, assignment, client = working_rater
    segment_id = uuid.uuid4()
    _put(client, assignment, segment_id, **_segment())
    _put(client, assignment, segment_id, **_segment(end=3.0, base_version=1))
    stale = _put(client, assignment, segment_id, **_segment(end=4.0, base_version=1))
    assert stale.status_code == 409
    body = stale.json()["error"]
    assert body["code"] == "conflict"
    assert body["details"]["current"]["version"] == 2
    assert body["details"]["current"]["end"] == 3.0
    assert Segment.objects.get(pk=segment_id).end == 3.0


def test_delete_is_idempotent_and_versioned_and_undo_revives(working_rater):
    _, _, assignment, client = working_rater
    segment_id = uuid.uuid4()
    _put(client, assignment, segment_id, **_segment())
    url = f"/api/assignments/{assignment.pk}/segments/{segment_id}"
    assert client.delete(url + "?base_version=7").status_code == 409
    gone = client.delete(url + "?base_version=1")
    assert gone.json() == {"id": str(segment_id), "deleted": True, "version": 2}
    assert client.delete(url + "?base_version=1").status_code == 200
    assert client.get(f"/api/assignments/{assignment.pk}/segments").json() == []
    revived = _put(client, assignment, segment_id, **_segment(base_version=2))
    assert revived.status_code == 200 and revived.json()["version"] == 3
    assert len(client.get(f"/api/assignments/{assignment.pk}/segments").json()) == 1


def test_overlapping_segments_are_refused_but_touching_edges_are_fine(working_rater):
    _, _, assignment, client = working_rater
    _put(client, assignment, uuid.uuid4(), **_segment(1.0, 2.0))
    touching = _put(client, assignment, uuid.uuid4(), **_segment(2.0, 3.0))
    assert touching.status_code == 200
    overlap = _put(client, assignment, uuid.uuid4(), **_segment(2.5, 3.5))
    assert overlap.status_code == 422
    assert overlap.json()["error"]["details"]["field"] == "start"
    assert Segment.objects.count() == 2


@pytest.mark.parametrize(
    "body, field",
    [
        (_segment(2.0, 1.0), "start"),
        (_segment(1.0, 9999.0), "end"),
        (_segment(keywords=[99999]), "keywords"),
        (_segment(level=None, emotion=3), "emotion"),
    ],
)
def test_invalid_segments_answer_422_in_the_envelope(working_rater, body, field):
    _, _, assignment, client = working_rater
    response = _put(client, assignment, uuid.uuid4(), **body)
    assert response.status_code == 422
    assert response.json()["error"]["details"]["field"] == field
    assert not Segment.objects.exists()


def test_a_segment_that_collapses_when_clipped_to_the_take_is_refused(working_rater):
    _, _, assignment, client = working_rater
    duration = round(assignment.take.duration, 3)
    # The end is within the rounding step past the take, so it is clipped to the take's end,
    # which leaves nothing of the segment.
    response = _put(client, assignment, uuid.uuid4(), **_segment(duration, duration + 0.001))
    assert response.status_code == 422, response.json()
    assert response.json()["error"]["details"]["field"] == "end"
    assert "at least one frame" in response.json()["error"]["message"]
    shorter = _put(client, assignment, uuid.uuid4(), **_segment(1.0, 1.004))
    assert shorter.status_code == 422
    assert not Segment.objects.exists()
    one_frame = _put(client, assignment, uuid.uuid4(), **_segment(1.0, 1.0 + 1 / 120))
    assert one_frame.status_code == 200, one_frame.json()


@pytest.mark.parametrize(
    "field, value",
    [
        ("start", "3"),
        ("end", "5.0"),
        ("start", True),
        ("level", "3"),
        ("level", 3.0),
        ("level", True),
        ("base_version", "0"),
        ("related", "true"),
        ("related", 1),
        ("keywords", ["0"]),
    ],
)
def test_numbers_and_flags_must_have_their_json_types(working_rater, field, value):
    _, _, assignment, client = working_rater
    response = _put(client, assignment, uuid.uuid4(), **{**_segment(), field: value})
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "validation"
    assert not Segment.objects.exists()
    # An integer where a number of seconds is wanted is a number all the same.
    assert _put(client, assignment, uuid.uuid4(), **_segment(1, 2)).status_code == 200


def test_heartbeat_time_must_be_a_number(working_rater):
    _, _, assignment, client = working_rater
    response = client.post(
        f"/api/assignments/{assignment.pk}/heartbeat",
        data=json.dumps({"active_seconds": "5"}),
        content_type="application/json",
    )
    assert response.status_code == 422


def test_schema_violations_use_the_same_envelope(working_rater):
    _, _, assignment, client = working_rater
    response = _put(client, assignment, uuid.uuid4(), base_version=0, start=1, end=2, level=11)
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "validation"
    bad_uuid = _put(client, assignment, "not-a-uuid", **_segment())
    assert bad_uuid.status_code == 422 and "error" in bad_uuid.json()


def test_submit_lists_missing_keywords_then_succeeds(working_rater):
    _, _, assignment, client = working_rater
    segment_id = uuid.uuid4()
    _put(client, assignment, segment_id, **_segment(level=5))
    refused = client.post(f"/api/assignments/{assignment.pk}/submit")
    assert refused.status_code == 422
    problems = refused.json()["error"]["details"]["problems"]
    assert problems == [{"segment": str(segment_id), "problem": "keywords required for level ≥ 2"}]
    _put(client, assignment, segment_id, **_segment(level=5, keywords=[1], base_version=1))
    done = client.post(f"/api/assignments/{assignment.pk}/submit")
    assert done.status_code == 200 and done.json()["status"] == "submitted"
    assert done.json()["read_only"] is True
    late = _put(client, assignment, uuid.uuid4(), **_segment(5.0, 6.0))
    assert late.status_code == 403 and late.json()["error"]["code"] == "read_only"


def test_other_raters_assignments_answer_404(working_rater, demo_dir):
    project, _, assignment, _ = working_rater
    intruder = make_rater("intruder", project)
    other = Client()
    other.force_login(intruder)
    assert other.get(f"/api/assignments/{assignment.pk}").status_code == 404
    response = _put(other, assignment, uuid.uuid4(), **_segment())
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "not_found"
    removed = other.delete(
        f"/api/assignments/{assignment.pk}/segments/{uuid.uuid4()}?base_version=0"
    )
    assert removed.status_code == 404 and removed.json()["error"]["code"] == "not_found"
    assert not Segment.objects.exists()


def test_staff_read_any_assignment_but_cannot_write_it(working_rater):
    project, _, assignment, _ = working_rater
    staff = Client()
    staff.force_login(make_rater("boss", staff=True))
    detail = staff.get(f"/api/assignments/{assignment.pk}")
    assert detail.status_code == 200 and detail.json()["read_only"] is True
    assert _put(staff, assignment, uuid.uuid4(), **_segment()).status_code == 403


def test_anonymous_requests_answer_401_in_the_envelope(working_rater):
    _, _, assignment, _ = working_rater
    response = Client().get(f"/api/assignments/{assignment.pk}")
    assert response.status_code == 401
    assert response.json()["error"]["code"] == "not_authenticated"


def test_unsafe_methods_need_the_csrf_token(working_rater):
    _, rater, assignment, _ = working_rater
    strict = Client(enforce_csrf_checks=True)
    strict.force_login(rater)
    response = _put(strict, assignment, uuid.uuid4(), **_segment())
    assert response.status_code in (401, 403)
    assert not Segment.objects.exists()


def test_openapi_schema_is_published(client):
    schema = client.get("/api/openapi.json").json()
    paths = schema["paths"]
    assert "/api/assignments/{assignment_id}/segments/{segment_id}" in paths
    assert {"put", "delete"} <= set(paths["/api/assignments/{assignment_id}/segments/{segment_id}"])
    assert "/api/projects/{slug}/next" in paths


def test_my_assignments_lists_only_mine(working_rater):
    project, rater, assignment, client = working_rater
    other = make_rater("other", project)
    assignment_next(project=project, rater=other)
    listed = client.get("/api/assignments").json()
    assert [row["id"] for row in listed] == [assignment.pk]
    assert listed[0]["url"] == reverse("annotator:tool", args=[assignment.pk])


def test_heartbeat_renews_the_lease_and_adds_time_spent(working_rater):
    _, _, assignment, client = working_rater
    Assignment = type(assignment)
    Assignment.objects.filter(pk=assignment.pk).update(leased_until=None, active_seconds=10)
    response = client.post(
        f"/api/assignments/{assignment.pk}/heartbeat",
        data=json.dumps({"active_seconds": 42.5}),
        content_type="application/json",
    )
    assert response.status_code == 200 and response.json()["leased_until"]
    assignment.refresh_from_db()
    assert assignment.active_seconds == 52.5
    assert assignment.leased_until is not None
    too_much = client.post(
        f"/api/assignments/{assignment.pk}/heartbeat",
        data=json.dumps({"active_seconds": 99999}),
        content_type="application/json",
    )
    assert too_much.status_code == 422


def test_a_body_over_the_size_limit_answers_413_in_the_envelope(working_rater, settings):
    # Django answered its HTML 400 page (found while fuzzing the API, tests/annotator/test_fuzz_api.py).
    _, _, assignment, client = working_rater
    settings.DATA_UPLOAD_MAX_MEMORY_SIZE = 1000
    response = _put(client, assignment, uuid.uuid4(), **_segment(flag="x" * 2000))
    assert response.status_code == 413
    assert response.json()["error"]["code"] == "too_large"
    assert not Segment.objects.filter(assignment=assignment).exists()


@pytest.mark.parametrize("index", [2**31, 2**63, -1])
def test_keyword_indices_outside_the_column_answer_422(working_rater, index):
    # 2**63 made SQLite raise OverflowError: a 500 (found by tests/annotator/test_fuzz_api.py).
    _, _, assignment, client = working_rater
    response = _put(client, assignment, uuid.uuid4(), **_segment(keywords=[index]))
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "validation"
    assert not Segment.objects.filter(assignment=assignment).exists()


@pytest.mark.parametrize("slug", ["%00", "p%00", "p%20q", "%C3%A9"])
def test_a_slug_no_project_can_have_answers_404(working_rater, slug):
    # A NUL byte made PostgreSQL raise DataError: a 500 (found by tests/annotator/test_fuzz_api.py).
    _, _, _, client = working_rater
    response = client.post(f"/api/projects/{slug}/next")
    assert response.status_code == 404
    assert response.json()["error"] == {
        "code": "not_found",
        "message": "no such project",
        "details": {},
    }
