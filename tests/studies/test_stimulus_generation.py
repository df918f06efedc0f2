"""Stimuli generated from a model run: queued by the page, made by the task worker, usable only
once ready (pending and failed ones are shown with their progress or error)."""

from __future__ import annotations

import socket
from datetime import timedelta
from pathlib import Path

import pytest
from django.conf import settings as django_settings
from django.core.exceptions import ValidationError
from django.urls import reverse
from django.utils import timezone

from runs.models import ModelRun
from runs.services import model_run_create
from studies.models import Stimulus, StimulusGeneration
from studies.services import (
    question_add,
    stimulus_generation_execute,
    stimulus_generation_queue,
    study_create,
    study_open,
)
from studies.services import setup as services
from tests.annotator.factories import make_rater
from tests.workers import dead_pid

pytestmark = pytest.mark.django_db


@pytest.fixture
def staff_client(client):
    client.force_login(make_rater("boss", staff=True))
    return client


@pytest.fixture
def draft(label_project):
    study = study_create(slug="gen", title="Generated", label_project=label_project)
    question_add(study=study, key="quality", prompt="Rate it", anchors=("bad", "good"))
    return study


@pytest.fixture
def trained(label_project, django_capture_on_commit_callbacks):
    """Return a finished tiny run of the label project (one epoch)."""
    with django_capture_on_commit_callbacks(execute=True):
        run = model_run_create(project=label_project, config="tiny", epochs=1)
    run.refresh_from_db()
    assert run.status == "done", run.error
    return run


@pytest.fixture
def finished_run(label_project):
    """Return a run marked finished whose snapshot holds the takes' BVH files (no model)."""
    run_dir = Path(django_settings.VAR_DIR) / "runs" / "run-fake"
    (run_dir / "data").mkdir(parents=True)
    for take in label_project.takes.all():
        (run_dir / "data" / f"{take.stem}.bvh").write_text("")
    return ModelRun.objects.create(
        project=label_project, status=ModelRun.Status.DONE, run_dir=str(run_dir)
    )


def _post(client, study, take, run, **fields):
    data = {"kind": "generated", "take": take.stem, "start": 0.5, "end": 2.5, "model_run": run.pk}
    return client.post(reverse("studies:stimulus_add", args=[study.slug]), {**data, **fields})


@pytest.mark.slow
def test_the_page_queues_the_generation_and_the_worker_makes_the_stimulus(
    staff_client, draft, trained, label_project, django_capture_on_commit_callbacks, monkeypatch
):
    from runs import services as run_services

    calls = []
    real = run_services.model_run_generate_take

    def counted(**kwargs):
        calls.append(kwargs["stem"])
        return real(**kwargs)

    monkeypatch.setattr(services, "model_run_generate_take", counted)
    take = label_project.takes.order_by("stem").first()
    with django_capture_on_commit_callbacks(execute=False) as queued:
        response = _post(staff_client, draft, take, trained)
    assert response.status_code == 302, response.content.decode()[:2000]
    # The request ran no inference: it only queued the work.
    assert calls == [] and not Stimulus.objects.filter(study=draft).exists()
    generation = StimulusGeneration.objects.get(study=draft)
    assert generation.status == "queued" and generation.method == f"camn-run-{trained.pk}"
    page = staff_client.get(reverse("studies:detail", args=[draft.slug])).content.decode()
    assert f'data-generation="{generation.pk}" data-status="queued"' in page
    assert "Pending (queued)" in page and 'http-equiv="refresh"' in page
    with pytest.raises(ValidationError, match="1 stimulus is still being generated"):
        study_open(study=draft)

    for callback in queued:  # the immediate task backend runs the task here, as a worker would
        callback()
    assert calls == [take.stem]
    generation.refresh_from_db()
    assert generation.status == "done", generation.error
    stimulus = generation.stimulus
    assert stimulus.kind == "generated" and stimulus.method == f"camn-run-{trained.pk}"
    assert stimulus.metrics.get("pck") is not None
    assert stimulus.params["source"] == f"model run {trained.pk}"
    assert (Path(trained.run_dir) / "generated" / f"{take.stem}.bvh").is_file()
    page = staff_client.get(reverse("studies:detail", args=[draft.slug])).content.decode()
    assert f'data-generation="{generation.pk}" data-status="done"' in page
    assert reverse("studies:stimulus_preview", args=[draft.slug, stimulus.pk]) in page
    assert 'http-equiv="refresh"' not in page
    assert study_open(study=draft).status == "open"


def test_what_cannot_be_generated_is_refused_in_the_request(
    staff_client, draft, finished_run, label_project, django_capture_on_commit_callbacks
):
    take = label_project.takes.order_by("stem").first()
    outside = _post(staff_client, draft, take, finished_run, end=take.duration + 5)
    assert outside.status_code == 200 and b"lies outside the take" in outside.content
    running = ModelRun.objects.create(project=label_project, status=ModelRun.Status.RUNNING)
    with pytest.raises(ValidationError, match="has not finished training"):
        stimulus_generation_queue(study=draft, model_run=running, take=take, start=0.5, end=2.5)
    (Path(finished_run.run_dir) / "data" / f"{take.stem}.bvh").unlink()
    with pytest.raises(ValidationError, match="not in run .*'s training snapshot"):
        stimulus_generation_queue(
            study=draft, model_run=finished_run, take=take, start=0.5, end=2.5
        )
    assert not StimulusGeneration.objects.exists()


def test_a_clip_is_queued_once_and_a_failure_is_shown_and_can_be_removed(
    staff_client,
    draft,
    finished_run,
    label_project,
    django_capture_on_commit_callbacks,
    monkeypatch,
):
    def broken(**kwargs):
        raise RuntimeError("CUDA out of memory")

    monkeypatch.setattr(services, "model_run_generate_take", broken)
    take = label_project.takes.order_by("stem").first()
    with django_capture_on_commit_callbacks(execute=False) as queued:
        assert _post(staff_client, draft, take, finished_run).status_code == 302
        again = _post(staff_client, draft, take, finished_run)
    assert again.status_code == 200 and b"is already generating" in again.content
    assert StimulusGeneration.objects.count() == 1
    for callback in queued:
        callback()
    generation = StimulusGeneration.objects.get()
    assert generation.status == "failed" and "CUDA out of memory" in generation.error
    assert not Stimulus.objects.exists()
    page = staff_client.get(reverse("studies:detail", args=[draft.slug])).content.decode()
    assert 'data-status="failed"' in page and "CUDA out of memory" in page
    # A failed generation no longer blocks the clip, and can be removed from the list.
    remove = reverse("studies:stimulus_generation_remove", args=[draft.slug, generation.pk])
    assert staff_client.post(remove).status_code == 302
    assert not StimulusGeneration.objects.exists()


def test_a_generation_removed_before_the_worker_took_it_does_nothing(
    draft, finished_run, label_project, django_capture_on_commit_callbacks, monkeypatch
):
    monkeypatch.setattr(services, "model_run_generate_take", lambda **kw: pytest.fail("ran"))
    take = label_project.takes.order_by("stem").first()
    with django_capture_on_commit_callbacks(execute=False):
        generation = stimulus_generation_queue(
            study=draft, model_run=finished_run, take=take, start=0.5, end=2.5
        )
    services.stimulus_generation_remove(generation=generation)
    assert stimulus_generation_execute(generation_id=generation.pk) is None


def test_a_running_generation_cannot_be_removed_and_one_whose_worker_died_is_requeued(
    draft, finished_run, label_project, django_capture_on_commit_callbacks, monkeypatch
):
    from common.worker_recovery import executions_recover_all

    enqueued = []
    monkeypatch.setattr(services, "stimulus_generation_enqueue", lambda **kw: enqueued.append(kw))
    take = label_project.takes.order_by("stem").first()
    generation = StimulusGeneration.objects.create(
        study=draft,
        model_run=finished_run,
        take=take,
        start=0.5,
        end=2.5,
        method="camn",
        source_segment=f"{take.stem}@500-2500",
        status=StimulusGeneration.Status.RUNNING,
        started_at=timezone.now(),
        heartbeat_at=timezone.now(),
        attempts=1,
        worker=f"{socket.gethostname()}:{dead_pid()}",
    )
    with pytest.raises(ValidationError, match="only a queued or failed generation"):
        services.stimulus_generation_remove(generation=generation)
    with django_capture_on_commit_callbacks(execute=True):
        lines = executions_recover_all(stale_after=timedelta(hours=1))
    assert lines == [f"Stimulus generation {generation.pk}: the worker had stopped; now queued."]
    generation.refresh_from_db()
    assert generation.status == "queued" and len(generation.interruptions) == 1
    assert enqueued == [{"generation_id": generation.pk}]
