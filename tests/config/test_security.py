"""Production settings: `check --deploy` is clean, security headers are sent, log-ins throttled."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from django.contrib.auth import get_user_model
from django.core.cache import cache
from django.urls import reverse

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def empty_cache():
    cache.clear()
    yield
    cache.clear()


@pytest.mark.slow
def test_check_deploy_is_clean_with_production_settings(tmp_path):
    env = {
        k: v
        for k, v in os.environ.items()
        # The browser tests set DJANGO_ALLOW_ASYNC_UNSAFE in this process; a deployment does not.
        if k
        not in ("DATABASE_URL", "DJANGO_DEBUG", "GESTURELAB_HTTPS", "DJANGO_ALLOW_ASYNC_UNSAFE")
    }
    env.update(
        SECRET_KEY="x" * 20 + "production-like-secret-key-with-enough-entropy-0123456789",
        ALLOWED_HOSTS="lab.example.org",
        GESTURELAB_VAR_DIR=str(tmp_path),
        DJANGO_SETTINGS_MODULE="config.settings",
    )
    result = subprocess.run(
        [sys.executable, "manage.py", "check", "--deploy", "--fail-level", "WARNING"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "System check identified no issues" in result.stdout


@pytest.mark.django_db
def test_pages_send_the_security_headers(client):
    response = client.get(reverse("login"))
    assert response["X-Frame-Options"] == "DENY"
    assert response["X-Content-Type-Options"] == "nosniff"
    assert response["Referrer-Policy"] == "same-origin"
    assert response["Cross-Origin-Opener-Policy"] == "same-origin"
    policy = response["Content-Security-Policy"]
    assert "default-src 'self'" in policy
    assert "object-src 'none'" in policy
    assert "frame-ancestors 'none'" in policy
    assert "'unsafe-eval'" not in policy
    script_src = re.search(r"script-src ([^;]*)", policy).group(1)
    assert "'unsafe-inline'" not in script_src


@pytest.mark.django_db
def test_the_tools_import_map_carries_the_nonce_of_the_policy(client, demo_dir):
    from annotator.services.assignments import assignment_next
    from tests.annotator.factories import make_project, make_rater

    project = make_project(demo_dir)
    rater = make_rater("r1", project)
    assignment = assignment_next(project=project, rater=rater).assignment
    client.force_login(rater)
    response = client.get(reverse("annotator:tool", args=[assignment.pk]))
    nonce = re.search(r"'nonce-([^']+)'", response["Content-Security-Policy"]).group(1)
    assert f'<script type="importmap" nonce="{nonce}">' in response.content.decode()
    again = client.get(reverse("annotator:tool", args=[assignment.pk]))
    assert nonce not in again["Content-Security-Policy"]


def _fail(client, username: str, address: str = "10.0.0.1"):
    return client.post(
        reverse("login"), {"username": username, "password": "wrong"}, REMOTE_ADDR=address
    )


@pytest.mark.django_db
def test_a_username_is_locked_from_an_address_after_too_many_failed_logins(client, settings):
    settings.GESTURELAB_LOGIN_THROTTLE = {"username": 3, "address": 100}
    get_user_model().objects.create_user("ann", password="right-password")
    assert [_fail(client, "ann").status_code for _ in range(3)] == [200, 200, 200]
    refused = client.post(
        reverse("login"),
        {"username": "ANN", "password": "right-password"},
        REMOTE_ADDR="10.0.0.1",
    )
    assert refused.status_code == 429
    assert int(refused["Retry-After"]) > 0
    assert "_auth_user_id" not in client.session
    # Another user from the same address is not affected.
    get_user_model().objects.create_user("bob", password="bobs-password")
    ok = client.post(
        reverse("login"), {"username": "bob", "password": "bobs-password"}, REMOTE_ADDR="10.0.0.1"
    )
    assert ok.status_code == 302


@pytest.mark.django_db
def test_failures_from_elsewhere_do_not_lock_the_owner_out(client, settings):
    settings.GESTURELAB_LOGIN_THROTTLE = {"username": 3, "address": 100}
    get_user_model().objects.create_user("ann", password="right-password")
    # Someone who knows the username fails on purpose, from several addresses.
    for address in ("10.0.0.7", "10.0.0.8"):
        assert [_fail(client, "ann", address).status_code for _ in range(4)] == [200] * 3 + [429]
    ok = client.post(
        reverse("login"),
        {"username": "ann", "password": "right-password"},
        REMOTE_ADDR="192.0.2.10",
    )
    assert ok.status_code == 302


@pytest.mark.django_db
def test_an_address_is_locked_after_too_many_failures_over_any_usernames(client, settings):
    settings.GESTURELAB_LOGIN_THROTTLE = {"username": 100, "address": 4}
    statuses = [_fail(client, f"guess{i}").status_code for i in range(6)]
    assert statuses == [200, 200, 200, 200, 429, 429]
    assert _fail(client, "guess9", address="10.0.0.2").status_code == 200


@pytest.mark.django_db
def test_successful_logins_do_not_count_towards_the_limit(client, settings):
    settings.GESTURELAB_LOGIN_THROTTLE = {"username": 2, "address": 2}
    get_user_model().objects.create_user("ann", password="right-password")
    for _ in range(5):
        response = client.post(reverse("login"), {"username": "ann", "password": "right-password"})
        assert response.status_code == 302
        client.logout()


@pytest.mark.django_db
def test_the_admin_login_is_throttled_too(client, settings):
    settings.GESTURELAB_LOGIN_THROTTLE = {"username": 2, "address": 100}
    url = reverse("admin:login")
    statuses = [
        client.post(url, {"username": "root", "password": "x"}).status_code for _ in range(3)
    ]
    assert statuses == [200, 200, 429]
