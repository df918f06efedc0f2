"""Participants never meet a developer page: plain 404/500 pages on their URLs even with debug on,
and a lost CSRF cookie gives a page with a way on (common/error_pages.py)."""

from __future__ import annotations

import pytest
from django.test import Client
from django.urls import reverse

from tests.studies.factories import make_study, start, to_trials

pytestmark = pytest.mark.django_db


@pytest.fixture
def debug_on(settings):
    settings.DEBUG = True


def _developer_page(content: bytes) -> bool:
    return b"DEBUG = True" in content or b"Traceback" in content or b"URLconf" in content


def test_unknown_participant_urls_get_a_plain_404_even_in_debug(client, debug_on):
    for path in ("/s/no-such-token/", "/s/no-such-token/nowhere/", "/studies/nope/start/"):
        response = client.get(path)
        assert response.status_code == 404, path
        assert not _developer_page(response.content), path
        assert b"Page not found" in response.content
    # Staff URLs keep Django's debug page: that server is a developer's.
    assert _developer_page(client.get("/no-such-staff-page/").content)


def test_a_server_error_on_a_participant_page_is_a_plain_500_in_debug(
    label_project, debug_on, monkeypatch
):
    study = make_study(label_project)
    client = Client(raise_request_exception=False)
    participant = start(client, study)

    def broken(*args, **kwargs):
        raise RuntimeError("secret internals")

    monkeypatch.setattr("studies.participant_views.participant_consent", broken)
    response = client.post(
        reverse("participate:consent", args=[participant.token]), {"consent": "yes"}
    )
    assert response.status_code == 500
    assert not _developer_page(response.content)
    assert b"secret internals" not in response.content
    assert b"Something went wrong" in response.content
    assert reverse("participate:resume", args=[participant.token]).encode() in response.content


def test_a_lost_csrf_cookie_lets_the_participant_go_on(label_project):
    study = make_study(label_project)
    browser = Client()
    participant = start(browser, study)
    to_trials(browser, participant)
    strict = Client(enforce_csrf_checks=True)
    strict.cookies = browser.cookies  # the session, without a CSRF cookie or token
    strict.cookies.pop("csrftoken", None)
    response = strict.post(
        reverse("participate:trial", args=[participant.token, 1]), {"q_quality": 3}
    )
    assert response.status_code == 403
    assert b"This page has expired" in response.content
    assert (
        not _developer_page(response.content)
        and b"CSRF verification failed" not in response.content
    )
    continue_link = reverse("participate:resume", args=[participant.token])
    assert f'href="{continue_link}"'.encode() in response.content


def test_a_lost_csrf_cookie_on_a_staff_form_offers_the_page_again(client):
    strict = Client(enforce_csrf_checks=True)
    response = strict.post(reverse("login"), {"username": "x", "password": "y"})
    assert response.status_code == 403
    assert b"The form could not be sent" in response.content
    assert b"CSRF verification failed" not in response.content


def test_staff_pages_say_when_debug_is_on(client, settings, django_user_model):
    client.force_login(django_user_model.objects.create_user("boss", is_staff=True))
    settings.DEBUG = False
    assert b'id="debug-banner"' not in client.get(reverse("annotator:home")).content
    settings.DEBUG = True
    page = client.get(reverse("annotator:home")).content
    assert b'id="debug-banner"' in page and b"not a deployment" in page
