"""A task worker killed mid-run: the run resumes from its checkpoint (or fails), the active run stays."""

from __future__ import annotations

import json
import os
import signal
import socket
import time
from datetime import timedelta
from pathlib import Path

import pytest
from django.conf import settings as django_settings
from django.urls import reverse
from django.utils import timezone

from runs.models import ModelRun
from runs.services import MAX_RESUMES, model_run_create, model_runs_recover
from tests.annotator.factories import import_rater_labels, make_project, make_rater
from tests.workers import DB_BACKEND, dead_pid, worker_env, worker_start

# Generous bounds on waiting for a subprocess; the assertions never depend on timing.
WAIT_S = 120
# Enough tiny epochs (a fraction of a second each here) that the kill lands mid-training.
EPOCHS = 20


def _running_run(project, **fields) -> ModelRun:
    return ModelRun.objects.create(
        project=project,
        status=ModelRun.Status.RUNNING,
        run_dir=str(Path(django_settings.VAR_DIR) / "runs" / "run-x"),
        started_at=timezone.now(),
        heartbeat_at=timezone.now(),
        attempts=1,
        **fields,
    )


# --- recovery rules, in process ------------------------------------------------------------


@pytest.fixture
def project(demo_dir):
    return make_project(demo_dir, slug="sem", kind="semantic")


@pytest.fixture
def active(project):
    return ModelRun.objects.create(project=project, status=ModelRun.Status.DONE, is_active=True)


@pytest.mark.django_db
def test_a_run_whose_worker_process_is_gone_is_queued_to_resume(
    project, active, django_capture_on_commit_callbacks, monkeypatch
):
    enqueued = []
    monkeypatch.setattr(
        "runs.services.model_runs.model_run_enqueue", lambda **kw: enqueued.append(kw)
    )
    run = _running_run(
        project, worker=f"{socket.gethostname()}:{dead_pid()}", progress={"epoch": 3}
    )
    alive = _running_run(project, worker=f"{socket.gethostname()}:{os.getppid()}")
    with django_capture_on_commit_callbacks(execute=True):
        recovered = model_runs_recover(stale_after=timedelta(hours=1))
    assert [r.pk for r in recovered] == [run.pk]
    run.refresh_from_db()
    assert run.status == "queued" and not run.is_active
    assert run.interruptions[0]["attempt"] == 1 and run.interruptions[0]["epoch"] == 3
    assert enqueued == [{"run_id": run.pk, "config": "tiny"}]
    alive.refresh_from_db()
    assert alive.status == "running"
    active.refresh_from_db()
    assert active.is_active


@pytest.mark.django_db
def test_a_run_on_another_host_is_recovered_only_when_its_heartbeat_is_stale(project, active):
    fresh = _running_run(project, worker="elsewhere:1")
    stale = _running_run(project, worker="elsewhere:2")
    ModelRun.objects.filter(pk=stale.pk).update(heartbeat_at=timezone.now() - timedelta(hours=2))
    recovered = model_runs_recover(stale_after=timedelta(minutes=5))
    assert [r.pk for r in recovered] == [stale.pk]
    assert ModelRun.objects.get(pk=fresh.pk).status == "running"


@pytest.mark.django_db
def test_after_the_last_resume_the_run_fails_with_the_reason_and_the_page_says_so(
    project, active, client
):
    previous = [{"attempt": n, "worker": "w:1", "epoch": n} for n in range(1, MAX_RESUMES + 1)]
    run = _running_run(project, worker="elsewhere:3", interruptions=previous)
    ModelRun.objects.filter(pk=run.pk).update(
        attempts=MAX_RESUMES + 1, heartbeat_at=timezone.now() - timedelta(hours=1)
    )
    (recovered,) = model_runs_recover(stale_after=timedelta(minutes=5))
    assert recovered.status == "failed" and not recovered.is_active
    assert f"worker stopped during training (attempt {MAX_RESUMES + 1})" in recovered.error
    active.refresh_from_db()
    assert active.is_active
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("runs:run_detail", args=[run.pk])).content.decode()
    assert page.count('data-attempt="') == MAX_RESUMES + 1
    assert "not resumed again" in page


@pytest.mark.django_db
def test_staff_recover_a_stale_run_from_its_page(project, active, client, monkeypatch):
    monkeypatch.setattr("runs.services.model_runs.model_run_enqueue", lambda **kw: None)
    run = _running_run(project, worker="elsewhere:4")
    ModelRun.objects.filter(pk=run.pk).update(heartbeat_at=timezone.now() - timedelta(hours=1))
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("runs:run_detail", args=[run.pk])).content.decode()
    assert 'id="run-stale"' in page
    response = client.post(reverse("runs:run_recover", args=[run.pk]))
    assert response.status_code == 302
    run.refresh_from_db()
    assert run.status == "queued" and len(run.interruptions) == 1


@pytest.mark.slow
@pytest.mark.django_db
def test_a_run_whose_worker_stopped_after_the_last_epoch_resumes_straight_to_evaluation(
    demo_dir, active, django_capture_on_commit_callbacks
):
    semantic = active.project
    import_rater_labels(semantic, demo_dir)
    with django_capture_on_commit_callbacks(execute=True):
        run = model_run_create(project=semantic, config="tiny", epochs=1)
    run.refresh_from_db()
    assert run.status == "done" and not run.is_active, run.error
    # As if the worker had been killed while it evaluated the test split.
    ModelRun.objects.filter(pk=run.pk).update(
        status=ModelRun.Status.RUNNING, metrics={}, worker=f"{socket.gethostname()}:{dead_pid()}"
    )
    with django_capture_on_commit_callbacks(execute=True):
        model_runs_recover()
    run.refresh_from_db()
    assert run.status == "done" and run.attempts == 2, run.error
    assert "srgr" in run.metrics and run.interruptions[0]["resumed_from_epoch"] == 1
    history = json.loads((Path(run.run_dir) / "model" / "history.json").read_text())
    assert [entry["epoch"] for entry in history["epochs"]] == [1]
    active.refresh_from_db()
    assert active.is_active and not run.is_active


@pytest.mark.django_db(transaction=True)
def test_the_heartbeat_thread_refreshes_the_run_until_the_execution_ends(project, monkeypatch):
    from common import worker_recovery

    monkeypatch.setattr(worker_recovery, "HEARTBEAT_INTERVAL_S", 0.01)
    long_ago = timezone.now() - timedelta(hours=1)
    run = _running_run(project, worker="w:1")
    ModelRun.objects.filter(pk=run.pk).update(heartbeat_at=long_ago)
    deadline = time.monotonic() + WAIT_S
    attempt_1 = ModelRun.objects.filter(pk=run.pk, attempts=1)
    with worker_recovery.Heartbeat(attempt_1, name="run") as beat:
        while ModelRun.objects.get(pk=run.pk).heartbeat_at == long_ago:
            assert time.monotonic() < deadline, "no heartbeat"
            time.sleep(0.01)
    assert not beat.thread.is_alive()
    # A beat of an attempt that was requeued since does not touch the run.
    ModelRun.objects.filter(pk=run.pk).update(heartbeat_at=long_ago, attempts=2)
    with worker_recovery.Heartbeat(attempt_1, name="run"):
        time.sleep(0.1)
    assert ModelRun.objects.get(pk=run.pk).heartbeat_at == long_ago


@pytest.mark.django_db
def test_a_run_that_is_not_queued_is_not_executed_again(project, active):
    from runs.services import model_run_execute

    again = model_run_execute(run_id=active.pk)
    assert again.status == "done" and again.attempts == 0 and again.is_active


@pytest.mark.django_db
def test_an_evaluation_whose_worker_is_gone_is_queued_again_on_its_runs_queue(
    project, active, django_capture_on_commit_callbacks, monkeypatch
):
    from common.worker_recovery import executions_recover_all
    from runs.models import ModelRunEvaluation

    enqueued = []
    monkeypatch.setattr(
        "runs.services.model_runs.model_run_evaluation_enqueue", lambda **kw: enqueued.append(kw)
    )
    evaluation = ModelRunEvaluation.objects.create(
        run=active,
        status=ModelRunEvaluation.Status.RUNNING,
        started_at=timezone.now(),
        heartbeat_at=timezone.now(),
        attempts=1,
        worker=f"{socket.gethostname()}:{dead_pid()}",
    )
    with django_capture_on_commit_callbacks(execute=True):
        lines = executions_recover_all(stale_after=timedelta(hours=1))
    assert lines == [
        f"Evaluation {evaluation.pk} of model run {active.pk}: the worker had stopped; now queued."
    ]
    evaluation.refresh_from_db()
    assert evaluation.status == "queued" and evaluation.interruptions[0]["attempt"] == 1
    assert enqueued == [{"evaluation_id": evaluation.pk, "config": "tiny"}]


# --- a real worker, killed mid-training ----------------------------------------------------


def _checkpoints(run: ModelRun) -> list[Path]:
    return sorted((Path(run.run_dir) / "model" / "checkpoints").glob("epoch_*.pt"))


@pytest.mark.slow
@pytest.mark.django_db(transaction=True)
def test_a_killed_worker_s_run_resumes_from_its_checkpoint_and_the_active_run_stays(
    demo_dir, settings, tmp_path, client
):
    from django_tasks_db.models import DBTaskResult

    from core_model.camn.train import load_checkpoint

    semantic = make_project(demo_dir, slug="sem", kind="semantic")
    import_rater_labels(semantic, demo_dir)
    active = ModelRun.objects.create(
        project=semantic, status=ModelRun.Status.DONE, is_active=True, metrics={"srgr": 0.5}
    )
    settings.TASKS = {"default": {"BACKEND": DB_BACKEND, "QUEUES": ["default", "gpu"]}}
    run = model_run_create(project=semantic, config="tiny", epochs=EPOCHS)
    env = worker_env(settings)
    first_log, second_log = tmp_path / "worker-1.log", tmp_path / "worker-2.log"
    worker = worker_start(env, first_log)
    try:
        deadline = time.monotonic() + WAIT_S
        while len(_checkpoints(run)) < 2:
            assert worker.poll() is None, first_log.read_text()
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.05)
        worker.send_signal(signal.SIGKILL)
        worker.wait(WAIT_S)
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()
    run.refresh_from_db()
    killed_at = load_checkpoint(_checkpoints(run)[-1])
    killed_epoch = int(killed_at["epoch"])
    assert run.status == "running" and killed_epoch < EPOCHS
    assert not run.is_active
    active.refresh_from_db()
    assert active.is_active
    orphan = DBTaskResult.objects.get()
    assert orphan.status == "RUNNING"  # what django-tasks-db leaves behind

    # A new worker (--batch: it exits once the queue is empty) resumes the run.
    restarted = worker_start(env, second_log, "--batch")
    try:
        restarted.wait(WAIT_S * 2)
    finally:
        if restarted.poll() is None:
            restarted.kill()
            restarted.wait()
    log = second_log.read_text()
    run.refresh_from_db()
    assert run.status == "done", f"{run.error}\n{log}"
    assert f"Model run {run.pk}: the worker had stopped; now queued." in log
    assert run.attempts == 2 and not run.is_active
    (stop,) = run.interruptions
    assert stop["attempt"] == 1 and stop["resumed_from_epoch"] == killed_epoch
    history = json.loads((Path(run.run_dir) / "model" / "history.json").read_text())
    epochs = [entry["epoch"] for entry in history["epochs"]]
    assert epochs == list(range(1, EPOCHS + 1))
    # The epochs before the kill are the killed worker's own (their times are not re-measured).
    assert history["epochs"][:killed_epoch] == json.loads(killed_at["history"])["epochs"]
    active.refresh_from_db()
    assert active.is_active and ModelRun.objects.filter(is_active=True).count() == 1
    rows = {row.status: row for row in DBTaskResult.objects.all()}
    assert set(rows) == {"FAILED", "SUCCESSFUL"}
    assert rows["FAILED"].exception_class_path.endswith("WorkerStopped")
    assert "attempt 1" in rows["FAILED"].traceback
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("runs:run_detail", args=[run.pk])).content.decode()
    assert f"resumed from the checkpoint of epoch {killed_epoch}" in page
