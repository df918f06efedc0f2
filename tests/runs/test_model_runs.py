"""Model runs: snapshot the fused labels, train tiny CaMN in the task, record progress, activate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from django.urls import reverse

from core_model.runs.models import ModelRun
from core_model.runs.services import model_run_activate, model_run_create
from tests.annotator.factories import import_rater_labels, make_project, make_rater

pytestmark = pytest.mark.django_db


@pytest.fixture
def labelled(demo_dir):
    semantic = make_project(demo_dir, slug="sem", kind="semantic")
    emotion = make_project(demo_dir, slug="emo", kind="emotion")
    for project in (semantic, emotion):
        import_rater_labels(project, demo_dir)
    return semantic, emotion


def _run(project, emotion, capture, **options) -> ModelRun:
    with capture(execute=True):
        run = model_run_create(project=project, emotion_project=emotion, config="tiny", **options)
    run.refresh_from_db()
    return run


def test_a_run_snapshots_the_labels_trains_and_becomes_active(
    labelled, django_capture_on_commit_callbacks
):
    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    assert run.status == "done", run.error
    manifest = json.loads((Path(run.run_dir) / "data" / "manifest.json").read_text())
    assert run.labels_hash == manifest["content_hash"]
    assert {p["slug"] for p in manifest["projects"]} == {"sem", "emo"}
    assert run.progress["epoch"] == run.progress["epochs"] == 1
    assert "loss" in " ".join(run.progress["losses"])
    assert list((Path(run.run_dir) / "model" / "checkpoints").glob("epoch_*.pt"))
    assert {"fgd", "srgr", "beat_align", "l1_diversity"} <= set(run.metrics)
    assert run.metrics["test_takes"] >= 1
    assert run.metrics["srgr"] >= 0 and run.metrics["l1_diversity"] >= 0
    generated = list((Path(run.run_dir) / "model" / "test").glob("*.bvh"))
    assert len(generated) == run.metrics["test_takes"]
    assert run.is_active  # the project's first finished run


def test_a_failed_run_records_its_error_and_keeps_the_active_run(
    labelled, django_capture_on_commit_callbacks, monkeypatch
):
    semantic, emotion = labelled
    good = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)

    def broken(*args, **kwargs):
        raise RuntimeError("out of memory")

    monkeypatch.setattr("core_model.camn.train.train", broken)
    bad = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    assert bad.status == "failed" and "out of memory" in bad.error
    good.refresh_from_db()
    assert good.is_active and not bad.is_active
    with pytest.raises(ValueError, match="only a finished run"):
        model_run_activate(run=bad)


def test_fine_tuning_starts_from_the_active_run(labelled, django_capture_on_commit_callbacks):
    semantic, emotion = labelled
    first = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    second = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1, fine_tune=True)
    assert second.init_from == first and second.status == "done", second.error
    assert not second.is_active
    model_run_activate(run=second)
    first.refresh_from_db()
    assert not first.is_active and ModelRun.objects.get(pk=second.pk).is_active


def test_run_pages_for_staff_only(labelled, client, django_capture_on_commit_callbacks):
    semantic, emotion = labelled
    client.force_login(make_rater("r", semantic))
    assert client.get(reverse("runs:run_list", args=["sem"])).status_code == 302
    client.force_login(make_rater("boss", staff=True))
    with django_capture_on_commit_callbacks(execute=True):
        response = client.post(
            reverse("runs:run_list", args=["sem"]),
            {"config": "tiny", "start": "scratch", "epochs": 1, "emotion_project": emotion.pk},
        )
    run = ModelRun.objects.get()
    assert response.url == reverse("runs:run_detail", args=[run.pk])
    page = client.get(response.url)
    assert page.status_code == 200 and b'data-key="srgr"' in page.content
    progress = client.get(reverse("runs:run_progress", args=[run.pk])).json()
    assert progress["status"] == "done"


def test_fine_tuning_without_an_active_run_is_refused_on_the_page(labelled, client):
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("runs:run_list", args=["sem"]), {"config": "tiny", "start": "fine_tune"}
    )
    assert response.status_code == 200
    assert b"no active run to fine-tune from" in response.content
    assert not ModelRun.objects.exists()


def test_a_finished_run_generates_a_study_stimulus(
    labelled, client, django_capture_on_commit_callbacks
):
    from studies.models import Stimulus
    from studies.services import study_create

    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    study = study_create(slug="gen", title="Generated", label_project=semantic)
    take = semantic.takes.order_by("stem").first()
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("studies:stimulus_add", args=["gen"]),
        {"kind": "generated", "take": take.stem, "start": 0.5, "end": 2.5, "model_run": run.pk},
    )
    assert response.status_code == 302, response.content.decode()[:2000]
    stimulus = Stimulus.objects.get(study=study)
    assert stimulus.kind == "generated" and stimulus.method == f"camn-run-{run.pk}"
    assert stimulus.metrics.get("pck") is not None
    assert (Path(run.run_dir) / "generated" / f"{take.stem}.bvh").is_file()


def test_runs_go_to_the_queue_of_their_config_and_train_on_the_configured_device(
    settings, monkeypatch
):
    from core_model.runs import services, tasks

    sent = []

    class FakeTask:
        def using(self, *, queue_name):
            return type("Bound", (), {"enqueue": lambda _, **kw: sent.append((queue_name, kw))})()

    monkeypatch.setattr(tasks, "model_run_train", FakeTask())
    settings.GESTURELAB_RUN_QUEUES = {"tiny": "default", "beat": "gpu"}
    services.model_run_enqueue(run_id=7, config="beat")
    services.model_run_enqueue(run_id=8, config="tiny")
    assert sent == [("gpu", {"run_id": 7}), ("default", {"run_id": 8})]

    settings.GESTURELAB_TRAIN_DEVICE = "cuda:1"
    assert services.train_device() == "cuda:1"
    settings.GESTURELAB_TRAIN_DEVICE = "auto"
    monkeypatch.setattr("torch.cuda.is_available", lambda: False)
    assert services.train_device() == "cpu"
    monkeypatch.setattr("torch.cuda.is_available", lambda: True)
    assert services.train_device() == "cuda"
