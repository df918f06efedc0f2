"""The Redis/RQ task backend for a worker fleet: a task enqueued by the app runs in `rqworker`."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from core_model.demo import make_demo_data
from scripts.devserver import free_port

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

ENQUEUE = """
from pathlib import Path
from django.db import transaction
from annotator.services import import_job_create, project_get_or_create
project, _ = project_get_or_create(slug="fleet", kind="semantic")
with transaction.atomic():
    job = import_job_create(project=project, user=None, upload_dir=Path({upload!r}))
print(job.pk)
"""
REPORT = """
from annotator.models import ImportJob, Take
job = ImportJob.objects.get()
print(job.status, job.done, job.total, Take.objects.count())
"""


@pytest.fixture
def redis_url():
    port = free_port()
    server = subprocess.Popen(
        ["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", ""],
        stdout=subprocess.DEVNULL,
    )
    try:
        yield f"redis://127.0.0.1:{port}/0"
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_a_task_enqueued_on_the_rq_backend_runs_in_an_rq_worker(tmp_path, redis_url):
    env = {k: v for k, v in os.environ.items() if not k.startswith("DJANGO_SETTINGS")}
    env.update(
        DATABASE_URL=f"sqlite:///{tmp_path / 'db.sqlite3'}",
        GESTURELAB_VAR_DIR=str(tmp_path / "var"),
        MEDIA_ROOT=str(tmp_path / "media"),
        GESTURELAB_TASKS_BACKEND="django_tasks_rq.RQBackend",
        GESTURELAB_REDIS_URL=redis_url,
    )
    upload = tmp_path / "upload"
    make_demo_data(upload, takes=1, seconds=3.0, seed=3)

    def manage(*args: str) -> str:
        result = subprocess.run(
            [sys.executable, "manage.py", *args],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 0, result.stdout + result.stderr
        return result.stdout

    manage("migrate", "-v", "0")
    manage("shell", "-v", "0", "-c", ENQUEUE.format(upload=str(upload)))
    assert manage("shell", "-v", "0", "-c", REPORT).split() == ["queued", "0", "0", "0"]
    log = manage("rqworker", "default", "--job-class", "django_tasks_rq.Job", "--burst")
    assert manage("shell", "-v", "0", "-c", REPORT).split() == ["done", "1", "1", "1"], log
