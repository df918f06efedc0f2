"""Login, the project list and take files: who sees what."""

from __future__ import annotations

import pytest
from django.contrib.auth import get_user_model
from django.urls import reverse

from annotator.models import Assignment, Take
from annotator.services import project_annotators_add, project_get_or_create, takes_import_dir
from annotator.services.assignments import (
    assignment_gold_start,
    assignment_next,
    assignment_submit,
    project_take_gold_set,
)
from tests.annotator.factories import put_segment

pytestmark = pytest.mark.django_db


@pytest.fixture
def projects(demo_dir):
    semantic, _ = project_get_or_create(slug="sem", kind="semantic", name="Semantic study")
    emotion, _ = project_get_or_create(slug="emo", kind="emotion", name="Emotion study")
    takes_import_dir(root=demo_dir, project=semantic)
    return semantic, emotion


def _user(name: str, *, staff: bool = False):
    return get_user_model().objects.create_user(name, password="pw", is_staff=staff)


def test_anonymous_visitors_are_sent_to_login(client):
    response = client.get(reverse("annotator:home"))
    assert response.status_code == 302 and response.url.startswith(reverse("login"))


def test_login_with_password_shows_the_project_list(client, projects):
    _user("rater")
    project_annotators_add(project=projects[0], users=[get_user_model().objects.get()])
    response = client.post(reverse("login"), {"username": "rater", "password": "pw"}, follow=True)
    assert b"Semantic study" in response.content
    assert b"Emotion study" not in response.content


def test_staff_see_every_project_with_take_counts(client, projects):
    client.force_login(_user("boss", staff=True))
    response = client.get(reverse("annotator:home"))
    projects_listed = list(response.context["projects"])
    assert [p.slug for p in projects_listed] == ["emo", "sem"]
    assert {p.slug: p.take_count for p in projects_listed} == {"emo": 0, "sem": 2}


def test_project_page_lists_its_takes(client, projects):
    client.force_login(_user("boss", staff=True))
    response = client.get(reverse("annotator:project_detail", args=["sem"]))
    assert response.status_code == 200
    stems = list(Take.objects.values_list("stem", flat=True))
    assert len(stems) == 2  # the demo takes, so the loop below checks something
    for stem in stems:
        assert stem.encode() in response.content


def test_annotators_cannot_open_projects_they_are_not_on(client, projects):
    client.force_login(_user("rater"))
    assert client.get(reverse("annotator:project_detail", args=["sem"])).status_code == 404


def test_take_media_are_served_only_to_the_takes_raters_and_staff(client, projects):
    url_for = lambda take, kind: reverse("annotator:take_file", args=[take.pk, kind])  # noqa: E731
    rater = _user("rater")
    client.force_login(rater)
    project_annotators_add(project=projects[0], users=[rater])
    # A project member with no assignment of the take gets nothing of it.
    assignment = assignment_next(project=projects[0], rater=rater).assignment
    other = Take.objects.exclude(pk=assignment.take_id).first()
    assert client.get(url_for(other, "wav")).status_code == 404
    response = client.get(url_for(assignment.take, "wav"))
    assert response.status_code == 200
    assert b"".join(response.streaming_content)[:4] == b"RIFF"
    assert client.get(url_for(assignment.take, "nope")).status_code == 404
    # A released assignment no longer plays.
    Assignment.objects.filter(pk=assignment.pk).update(status=Assignment.Status.RELEASED)
    assert client.get(url_for(assignment.take, "wav")).status_code == 404


def test_a_gold_takes_stored_labels_are_not_served_to_the_rater_qualifying_on_it(client, projects):
    semantic = projects[0]
    gold = Take.objects.filter(files__kind="sem").first()
    staff = _user("boss", staff=True)
    reference = assignment_gold_start(project=semantic, take=gold, user=staff)
    put_segment(reference, staff, start=1.0, end=2.0, level=1)
    assignment_submit(assignment=reference, user=staff)
    project_take_gold_set(assignment=reference)
    rater = _user("newcomer")
    project_annotators_add(project=semantic, users=[rater])
    assignment = assignment_next(project=semantic, rater=rater).assignment
    assert assignment.take_id == gold.pk
    assert assignment.purpose == Assignment.Purpose.QUALIFICATION
    client.force_login(rater)
    for kind in ("sem", "emo", "bvh", "textgrid", "facial"):
        assert client.get(reverse("annotator:take_file", args=[gold.pk, kind])).status_code == 404
    for kind in ("wav", "playback_motion", "playback_skeleton", "peaks"):
        url = reverse("annotator:take_file", args=[gold.pk, kind])
        assert client.get(url).status_code == 200, kind
    client.force_login(staff)
    assert client.get(reverse("annotator:take_file", args=[gold.pk, "sem"])).status_code == 200


@pytest.mark.parametrize(
    "header, status, expected",
    [
        ("bytes=0-3", 206, slice(0, 4)),
        ("bytes=10-", 206, slice(10, None)),
        ("bytes=-6", 206, slice(-6, None)),
    ],
)
def test_take_media_answers_byte_ranges_for_seeking(client, projects, header, status, expected):
    take = Take.objects.first()
    client.force_login(_user("boss", staff=True))
    url = reverse("annotator:take_file", args=[take.pk, "wav"])
    whole = b"".join(client.get(url).streaming_content)
    response = client.get(url, headers={"Range": header})
    assert response.status_code == status
    body = b"".join(response.streaming_content)
    assert body == whole[expected]
    assert response["Content-Range"].endswith(f"/{len(whole)}")
    assert response["Accept-Ranges"] == "bytes"


def test_a_range_past_the_end_answers_416(client, projects):
    take = Take.objects.first()
    client.force_login(_user("boss", staff=True))
    url = reverse("annotator:take_file", args=[take.pk, "wav"])
    response = client.get(url, headers={"Range": "bytes=999999999-"})
    assert response.status_code == 416


def test_take_media_carry_an_etag_and_answer_304_when_unchanged(client, projects):
    take = Take.objects.first()
    client.force_login(_user("boss", staff=True))
    url = reverse("annotator:take_file", args=[take.pk, "playback_motion"])
    first = client.get(url)
    etag = first["ETag"]
    assert etag == f'"{take.files.get(kind="playback_motion").sha256}"'
    assert "private" in first["Cache-Control"]
    again = client.get(url, headers={"If-None-Match": etag})
    assert again.status_code == 304
    assert client.get(url, headers={"If-None-Match": '"other"'}).status_code == 200
