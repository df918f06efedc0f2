"""The settings module reads everything from the environment."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _settings_in_subprocess(env: dict[str, str], expression: str) -> subprocess.CompletedProcess:
    code = f"import django, os; os.environ['DJANGO_SETTINGS_MODULE']='config.settings'; django.setup(); from django.conf import settings; print({expression})"
    clean = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DATABASE_URL", "SECRET_KEY", "DJANGO_DEBUG", "GESTURELAB_HTTPS")
    }
    return subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, cwd=REPO, capture_output=True, text=True
    )


@pytest.mark.slow
def test_secret_key_is_required_when_debug_is_off():
    result = _settings_in_subprocess({}, "settings.DEBUG")
    assert result.returncode != 0
    assert "SECRET_KEY must be set" in result.stderr


@pytest.mark.slow
def test_debug_runs_without_a_secret_key():
    result = _settings_in_subprocess({"DJANGO_DEBUG": "1"}, "settings.DEBUG")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "True"


@pytest.mark.slow
def test_default_database_is_sqlite_in_var_with_wal_and_immediate_transactions(tmp_path):
    result = _settings_in_subprocess(
        {"DJANGO_DEBUG": "1", "GESTURELAB_VAR_DIR": str(tmp_path)},
        "settings.DATABASES['default']",
    )
    assert result.returncode == 0, result.stderr
    assert str(tmp_path / "gesturelab.sqlite3") in result.stdout
    assert "'transaction_mode': 'IMMEDIATE'" in result.stdout
    assert "journal_mode=WAL" in result.stdout and "'timeout': 20" in result.stdout


@pytest.mark.slow
def test_database_url_selects_postgresql():
    result = _settings_in_subprocess(
        {"DJANGO_DEBUG": "1", "DATABASE_URL": "postgres://u:p@db.example:5433/lab"},
        "settings.DATABASES['default']['ENGINE'], settings.DATABASES['default']['PORT']",
    )
    assert result.returncode == 0, result.stderr
    assert "postgresql" in result.stdout and "5433" in result.stdout


@pytest.mark.django_db
def test_sqlite_connection_runs_in_wal_mode():
    from django.db import connection

    if connection.vendor != "sqlite":
        pytest.skip("SQLite only")
    with connection.cursor() as cursor:
        cursor.execute("PRAGMA journal_mode")
        mode = cursor.fetchone()[0]
    assert mode == "wal"


@pytest.mark.slow
def test_media_root_comes_from_the_environment(tmp_path):
    result = _settings_in_subprocess(
        {"DJANGO_DEBUG": "1", "MEDIA_ROOT": str(tmp_path / "m")}, "settings.MEDIA_ROOT"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(tmp_path / "m")


@pytest.mark.slow
def test_production_settings_are_https_only():
    result = _settings_in_subprocess(
        {"SECRET_KEY": "x" * 50},
        "settings.SECURE_SSL_REDIRECT, settings.SESSION_COOKIE_SECURE, settings.SECURE_HSTS_SECONDS",
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "True True 3600"


@pytest.mark.slow
def test_participant_throttle_limits_come_from_the_environment():
    limits = "__import__('studies.throttle', fromlist=['_limit'])._limit"
    expression = f"{limits}('start'), {limits}('participant')"
    raised = _settings_in_subprocess(
        {"DJANGO_DEBUG": "1", "GESTURELAB_STUDY_THROTTLE_START": "5000"}, expression
    )
    assert raised.returncode == 0, raised.stderr
    assert raised.stdout.strip() == "5000 240"  # the other scope keeps its default
    default = _settings_in_subprocess({"DJANGO_DEBUG": "1"}, expression)
    assert default.stdout.strip() == "30 240"
