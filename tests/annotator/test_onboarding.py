"""Crowd onboarding: join links with Prolific/MTurk ids, bulk invitations, completion codes."""

from __future__ import annotations

import csv
import io

import pytest
from django.contrib.auth import authenticate, get_user_model
from django.test import Client
from django.urls import reverse

from annotator.models import Assignment, RaterProfile
from annotator.services.assignments import assignment_submit
from tests.annotator.factories import make_project, make_rater, put_segment

pytestmark = pytest.mark.django_db


def test_join_link_creates_a_prolific_rater_and_hands_out_a_take(demo_dir, client):
    project = make_project(demo_dir)
    url = reverse("annotator:join", args=[project.join_token]) + "?PROLIFIC_PID=5f3a9c&STUDY_ID=x"
    response = client.get(url, follow=True)
    user = get_user_model().objects.get(username="prolific-5f3a9c")
    assert not user.has_usable_password()
    assert RaterProfile.objects.get(user=user).external_id == "5f3a9c"
    assert project.annotators.filter(pk=user.pk).exists()
    assignment = Assignment.objects.get(rater=user)
    assert response.redirect_chain[-1][0] == reverse("annotator:tool", args=[assignment.pk])


def test_the_same_worker_id_returns_to_the_same_account(demo_dir):
    project = make_project(demo_dir)
    url = reverse("annotator:join", args=[project.join_token]) + "?workerId=A1B2"
    Client().get(url, follow=True)
    Client().get(url, follow=True)
    assert get_user_model().objects.filter(username="mturk-A1B2").count() == 1
    assert Assignment.objects.filter(rater__username="mturk-A1B2").count() == 1


def test_a_wrong_join_token_answers_404(client):
    assert client.get(reverse("annotator:join", args=["nope"])).status_code == 404


def test_completion_code_is_shown_when_the_quota_is_done(demo_dir, client):
    project = make_project(demo_dir, quota=1)
    client.get(
        reverse("annotator:join", args=[project.join_token]) + "?PROLIFIC_PID=p1", follow=True
    )
    user = get_user_model().objects.get(username="prolific-p1")
    assignment = Assignment.objects.get(rater=user)
    put_segment(assignment, user, start=1.0, end=2.0, level=1)
    assignment_submit(assignment=assignment, user=user)
    page = client.get(reverse("annotator:work", args=[project.slug]))
    assert page.status_code == 200
    assert project.completion_code.encode() in page.content


def test_staff_invite_raters_in_bulk_and_get_their_passwords(demo_dir, client):
    project = make_project(demo_dir)
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("annotator:raters_invite", args=[project.slug]),
        {"csv_text": "username,email\nann1,a@example.org\nann2\n"},
    )
    assert response["Content-Type"] == "text/csv"
    rows = list(csv.DictReader(io.StringIO(response.content.decode())))
    assert [r["username"] for r in rows] == ["ann1", "ann2"]
    for row in rows:
        assert authenticate(username=row["username"], password=row["password"]) is not None
    assert project.annotators.filter(username__in=["ann1", "ann2"]).count() == 2


def test_a_bad_invite_line_creates_nobody(demo_dir, client):
    project = make_project(demo_dir)
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("annotator:raters_invite", args=[project.slug]),
        {"csv_text": "good\nbad name!\n"},
    )
    assert response.status_code == 200 and b"not a valid username" in response.content
    assert not get_user_model().objects.filter(username="good").exists()


def _join(project, query: str, client: Client | None = None):
    client = client or Client()
    return client.get(reverse("annotator:join", args=[project.join_token]) + query, follow=True)


def test_ids_that_clean_to_the_same_name_stay_different_workers(demo_dir):
    project = make_project(demo_dir)
    first, second = _join(project, "?PROLIFIC_PID=x!"), _join(project, "?PROLIFIC_PID=x%3F")
    assert first.status_code == second.status_code == 200
    profiles = RaterProfile.objects.filter(source="prolific").order_by("pk")
    assert [p.external_id for p in profiles] == ["x!", "x?"]
    assert len({p.user.username for p in profiles}) == 2
    # Each id comes back to its own account.
    again = Client()
    _join(project, "?PROLIFIC_PID=x%3F", again)
    assert int(again.session["_auth_user_id"]) == profiles[1].user_id


def test_long_ids_sharing_a_prefix_do_not_collide_after_truncation(demo_dir):
    project = make_project(demo_dir)
    base = "a" * 170
    for suffix in ("1", "2"):
        assert _join(project, f"?PROLIFIC_PID={base}{suffix}").status_code == 200
    users = [p.user for p in RaterProfile.objects.filter(source="prolific")]
    assert len({u.username for u in users}) == 2
    assert all(len(u.username) <= 150 for u in users)
    assert sorted(p.external_id for p in RaterProfile.objects.all()) == [base + "1", base + "2"]


def test_a_join_never_takes_over_an_existing_account_of_that_name(demo_dir):
    project = make_project(demo_dir)
    invited = make_rater("prolific-abc")
    client = Client()
    assert _join(project, "?PROLIFIC_PID=abc", client).status_code == 200
    joined = RaterProfile.objects.get(source="prolific", external_id="abc").user
    assert joined.pk != invited.pk
    assert int(client.session["_auth_user_id"]) == joined.pk


def test_an_overlong_or_control_character_id_gets_a_page_not_a_500(demo_dir):
    project = make_project(demo_dir)
    too_long = _join(project, "?PROLIFIC_PID=" + "z" * 201)
    assert too_long.status_code == 400
    assert b"at most 200" in too_long.content
    control = _join(project, "?PROLIFIC_PID=a%0Ab")
    assert control.status_code == 400
    assert not RaterProfile.objects.exists()


def test_a_first_visit_that_loses_the_race_joins_the_winners_account(demo_dir, monkeypatch):
    from annotator.services import onboarding

    project = make_project(demo_dir)
    winner = onboarding.rater_join(project=project, source="prolific", external_id="p9")
    real = onboarding._profile_for
    calls = []

    def stale_first_look(source, external_id):
        calls.append(external_id)
        return None if len(calls) == 1 else real(source, external_id)

    monkeypatch.setattr(onboarding, "_profile_for", stale_first_look)
    again = onboarding.rater_join(project=project, source="prolific", external_id="p9")
    assert again.pk == winner.pk
    assert len(calls) == 2
    assert RaterProfile.objects.filter(external_id="p9").count() == 1


def test_invited_usernames_cannot_run_as_formulas_in_the_password_csv(demo_dir, client):
    project = make_project(demo_dir)
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("annotator:raters_invite", args=[project.slug]),
        {"csv_text": "@evil,a@example.org\n-ann\n"},
    )
    rows = list(csv.DictReader(io.StringIO(response.content.decode())))
    assert [r["username"] for r in rows] == ["'@evil", "'-ann"]
    assert get_user_model().objects.filter(username="@evil").exists()


def test_a_join_link_from_before_the_annotation_prefix_is_sent_on_with_its_query(client):
    response = client.get("/join/abc123/?PROLIFIC_PID=p-7")
    assert response.status_code == 301
    assert response["Location"] == "/annotation/join/abc123/?PROLIFIC_PID=p-7"


def test_invited_raters_passwords_are_letters_and_digits_so_the_csv_keeps_them_verbatim():
    from annotator.services.onboarding import _password_new

    passwords = {_password_new() for _ in range(500)}
    assert len(passwords) == 500
    assert all(len(p) == 14 and p.isascii() and p.isalnum() for p in passwords)
