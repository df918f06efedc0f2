"""A task worker killed mid-import: the job is resumed (no take twice) or, after too many stops, failed."""

from __future__ import annotations

import io
import os
import shutil
import signal
import socket
import time
from datetime import timedelta
from pathlib import Path
from types import SimpleNamespace

import pytest
from django.conf import settings as django_settings
from django.core.management import call_command
from django.urls import reverse
from django.utils import timezone

from annotator.models import ImportJob, ProjectTake, Take, TakeFile
from annotator.services import (
    MAX_IMPORT_RESUMES,
    import_job_create,
    import_job_execute,
    import_jobs_recover,
    project_get_or_create,
    take_source_import,
)
from annotator.take_sources import takes_discover
from core_model.demo import make_demo_data
from tests.annotator.factories import make_rater
from tests.workers import DB_BACKEND, dead_pid, worker_env, worker_start

# Generous bounds on waiting for a subprocess; the assertions never depend on timing.
WAIT_S = 120


def _upload(source: Path) -> Path:
    """Return a copy of the takes under the var folder, as the upload page leaves it."""
    target = Path(django_settings.VAR_DIR) / "uploads" / f"up-{time.monotonic_ns()}"
    shutil.copytree(source, target)
    return target


def _running_job(project, upload_dir: Path | str = "/nonexistent", **fields) -> ImportJob:
    return ImportJob.objects.create(
        project=project,
        upload_dir=str(upload_dir),
        status=ImportJob.Status.RUNNING,
        started_at=timezone.now(),
        heartbeat_at=timezone.now(),
        attempts=1,
        **fields,
    )


@pytest.fixture
def project(db):
    return project_get_or_create(slug="sem", kind="semantic")[0]


@pytest.fixture
def enqueued(monkeypatch) -> list[dict]:
    """Return the list of enqueue calls of import_job_run (nothing is executed)."""
    calls: list[dict] = []
    monkeypatch.setattr(
        "annotator.tasks.import_job_run", SimpleNamespace(enqueue=lambda **kw: calls.append(kw))
    )
    return calls


@pytest.fixture(scope="module")
def three_takes(tmp_path_factory) -> Path:
    """Return a read-only folder of three short demo takes."""
    folder = tmp_path_factory.mktemp("three-takes")
    make_demo_data(folder, takes=3, seconds=4.0, seed=11, raters=1)
    return folder


# --- recovery decisions, in process --------------------------------------------------------


@pytest.mark.django_db
def test_a_job_whose_worker_process_is_gone_is_requeued_and_a_live_one_is_untouched(
    project, enqueued, django_capture_on_commit_callbacks
):
    gone = _running_job(project, worker=f"{socket.gethostname()}:{dead_pid()}", done=2, total=5)
    alive = _running_job(project, worker=f"{socket.gethostname()}:{os.getppid()}")
    with django_capture_on_commit_callbacks(execute=True):
        recovered = import_jobs_recover(stale_after=timedelta(hours=1))
    assert [job.pk for job in recovered] == [gone.pk]
    gone.refresh_from_db()
    assert gone.status == "queued" and gone.attempts == 1
    (stop,) = gone.interruptions
    assert stop["attempt"] == 1 and (stop["done"], stop["total"]) == (2, 5)
    assert enqueued == [{"job_id": gone.pk}]
    alive.refresh_from_db()
    assert alive.status == "running" and alive.interruptions == []


@pytest.mark.django_db
def test_a_job_on_another_host_is_requeued_only_when_its_heartbeat_is_stale(project, enqueued):
    fresh = _running_job(project, worker="elsewhere:1")
    stale = _running_job(project, worker="elsewhere:2")
    ImportJob.objects.filter(pk=stale.pk).update(heartbeat_at=timezone.now() - timedelta(hours=2))
    out = io.StringIO()
    call_command("recover_runs", "--stale-after", "300", stdout=out)
    assert f"Import job {stale.pk}: the worker had stopped; now queued." in out.getvalue()
    assert ImportJob.objects.get(pk=stale.pk).status == "queued"
    assert ImportJob.objects.get(pk=fresh.pk).status == "running"


@pytest.mark.django_db
def test_after_the_last_resume_the_job_fails_with_the_reason_and_the_page_says_so(
    project, enqueued, three_takes, client, django_capture_on_commit_callbacks
):
    upload = _upload(three_takes)
    previous = [{"attempt": n, "worker": "w:1", "resumed_at": "x"} for n in range(1, 3)]
    job = _running_job(project, upload, worker="elsewhere:3", interruptions=previous)
    ImportJob.objects.filter(pk=job.pk).update(
        attempts=MAX_IMPORT_RESUMES + 1, heartbeat_at=timezone.now() - timedelta(hours=1)
    )
    with django_capture_on_commit_callbacks(execute=True):
        (recovered,) = import_jobs_recover(stale_after=timedelta(minutes=5))
    assert recovered.status == "failed" and recovered.finished_at is not None
    assert (
        f"The worker stopped during the import (attempt {MAX_IMPORT_RESUMES + 1}); the import "
        f"job had been resumed {MAX_IMPORT_RESUMES} times already" in recovered.error
    )
    assert enqueued == [] and not upload.exists()
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:import_job", args=[job.pk])).content.decode()
    assert page.count('data-attempt="') == MAX_IMPORT_RESUMES + 1
    assert "not resumed again" in page and "resumed after the worker stopped" in page


@pytest.mark.django_db
def test_staff_recover_a_stale_job_from_its_page(project, enqueued, client):
    job = _running_job(project, worker="elsewhere:4")
    ImportJob.objects.filter(pk=job.pk).update(heartbeat_at=timezone.now() - timedelta(hours=1))
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:import_job", args=[job.pk])).content.decode()
    assert 'id="import-stale"' in page
    response = client.post(reverse("annotator:import_job_recover", args=[job.pk]))
    assert response.status_code == 302
    job.refresh_from_db()
    assert job.status == "queued" and len(job.interruptions) == 1
    page = client.get(reverse("annotator:import_job", args=[job.pk])).content.decode()
    assert 'id="import-stale"' not in page and "queued to resume" in page


@pytest.mark.django_db
def test_a_resumed_import_finishes_the_folder_without_importing_a_take_twice(
    project, three_takes, client, django_capture_on_commit_callbacks
):
    upload = _upload(three_takes)
    first, second, third = takes_discover(upload)
    # As the killed worker left it: the first take imported and reported, the second
    # imported (its transaction committed) but killed before the report was written.
    assert take_source_import(source=first, project=project).status == "imported"
    assert take_source_import(source=second, project=project).status == "imported"
    report = [{"stem": first.stem, "status": "imported", "message": "", "warnings": []}]
    job = _running_job(
        project,
        upload,
        worker=f"{socket.gethostname()}:{dead_pid()}",
        report=report,
        done=1,
        total=3,
    )
    with django_capture_on_commit_callbacks(execute=True):
        import_jobs_recover()
    job.refresh_from_db()
    assert job.status == "done" and job.attempts == 2, job.error
    stems = [row["stem"] for row in job.report]
    assert stems == [first.stem, second.stem, third.stem]
    assert [row["status"] for row in job.report] == ["imported", "unchanged", "imported"]
    assert Take.objects.count() == 3 and ProjectTake.objects.filter(project=project).count() == 3
    assert job.done == job.total == 3 and "resumed_at" in job.interruptions[0]
    assert not upload.exists()
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:import_job", args=[job.pk])).content.decode()
    assert "resumed after the worker stopped" in page


@pytest.mark.django_db
def test_a_job_that_is_not_queued_is_not_executed_again(project):
    done = ImportJob.objects.create(
        project=project, upload_dir="/nonexistent", status=ImportJob.Status.DONE
    )
    again = import_job_execute(job_id=done.pk)
    assert again.status == "done" and again.attempts == 0 and again.error == ""


# --- a real worker, killed mid-import ------------------------------------------------------


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_a_killed_worker_s_import_is_finished_by_the_next_worker_each_take_once(
    settings, tmp_path, client
):
    from django_tasks_db.models import DBTaskResult

    source = tmp_path / "takes"
    # Enough takes that the kill lands between the first one and the last.
    stems = make_demo_data(source, takes=12, seconds=20.0, seed=5, raters=1)
    project = project_get_or_create(slug="sem", kind="semantic")[0]
    settings.TASKS = {"default": {"BACKEND": DB_BACKEND, "QUEUES": ["default", "gpu"]}}
    job = import_job_create(project=project, user=None, upload_dir=_upload(source))
    env = worker_env(settings)
    first_log, second_log = tmp_path / "worker-1.log", tmp_path / "worker-2.log"
    worker = worker_start(env, first_log, interval="0.1")
    try:
        deadline = time.monotonic() + WAIT_S
        while ImportJob.objects.get(pk=job.pk).done < 1:
            assert worker.poll() is None, first_log.read_text()
            assert time.monotonic() < deadline, "the import did not start"
            time.sleep(0.02)
        worker.send_signal(signal.SIGKILL)
        worker.wait(WAIT_S)
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()
    job.refresh_from_db()
    assert job.status == "running" and 1 <= job.done < len(stems), (job.done, job.status)
    killed_after = job.done
    assert DBTaskResult.objects.get().status == "RUNNING"  # what django-tasks-db leaves behind

    # A new worker (--batch: it exits once the queue is empty) resumes the job.
    restarted = worker_start(env, second_log, "--batch", interval="0.1")
    try:
        restarted.wait(WAIT_S)
    finally:
        if restarted.poll() is None:
            restarted.kill()
            restarted.wait()
    log = second_log.read_text()
    job.refresh_from_db()
    assert job.status == "done", f"{job.error}\n{log}"
    assert f"Import job {job.pk}: the worker had stopped; now queued." in log
    assert job.attempts == 2 and job.done == job.total == len(stems)
    assert sorted(row["stem"] for row in job.report) == sorted(stems)
    assert {row["status"] for row in job.report} <= {"imported", "unchanged"}
    assert sorted(Take.objects.values_list("stem", flat=True)) == sorted(stems)
    assert ProjectTake.objects.filter(project=project).count() == len(stems)
    # Whatever the killed worker had stored of the take it was writing is gone or reused: every
    # file under the takes' folder is one a take refers to.
    media = Path(django_settings.MEDIA_ROOT)
    on_disk = {str(p.relative_to(media)) for p in (media / "takes").rglob("*") if p.is_file()}
    assert on_disk == set(TakeFile.objects.values_list("file", flat=True))
    (stop,) = job.interruptions
    assert stop["attempt"] == 1 and stop["done"] == killed_after and "resumed_at" in stop
    rows = {row.status: row for row in DBTaskResult.objects.all()}
    assert set(rows) == {"FAILED", "SUCCESSFUL"}
    assert rows["FAILED"].exception_class_path.endswith("WorkerStopped")
    assert "during the import (attempt 1)" in rows["FAILED"].traceback
    assert not Path(job.upload_dir).exists()
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:import_job", args=[job.pk])).content.decode()
    assert "resumed after the worker stopped" in page
