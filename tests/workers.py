"""Helpers for tests that run a real `manage.py db_worker` beside the test database."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from urllib.parse import quote

from django.db import connection

REPO = Path(__file__).resolve().parents[1]
DB_BACKEND = "django_tasks_db.DatabaseBackend"


def dead_pid() -> int:
    """Return the pid of a process that has exited and been reaped."""
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


def shared_database_url() -> str:
    """Return a DATABASE_URL naming the database this test runs on (SQLite or PostgreSQL)."""
    db = connection.settings_dict
    if connection.vendor == "sqlite":
        return f"sqlite:///{db['NAME']}"
    if connection.vendor == "postgresql":
        credentials = quote(db["USER"] or "", safe="")
        if db["PASSWORD"]:
            credentials += ":" + quote(db["PASSWORD"], safe="")
        host = f"{credentials}@{db['HOST'] or 'localhost'}:{db['PORT'] or 5432}"
        return f"postgres://{host}/{db['NAME']}"
    raise NotImplementedError(f"no worker test on {connection.vendor}")


def worker_env(settings) -> dict:
    """Return the environment of a worker that shares this test's database, queue and folders."""
    return {
        **os.environ,
        "DATABASE_URL": shared_database_url(),
        "GESTURELAB_TASKS_BACKEND": DB_BACKEND,
        "GESTURELAB_VAR_DIR": str(settings.VAR_DIR),
        "MEDIA_ROOT": str(settings.MEDIA_ROOT),
    }


def worker_start(env: dict, log: Path, *extra: str, interval: str = "0.2") -> subprocess.Popen:
    """Return a started `manage.py db_worker` whose output goes to log (a pipe could fill up)."""
    with open(log, "w") as out:
        return subprocess.Popen(
            [sys.executable, "manage.py", "db_worker", "--queue-name", "*", "--interval", interval]
            + ["--no-startup-delay", "--no-reload", *extra],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
