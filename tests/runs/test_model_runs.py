"""Model runs: snapshot the fused labels, train tiny CaMN in the task, record progress, activate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from django.urls import reverse

from runs.models import ModelRun
from runs.services import model_run_activate, model_run_create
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


@pytest.mark.slow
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
    assert run.metrics["evaluated"] == {
        "checkpoint": "best.pt",
        "epoch": 1,
        "epochs": 1,
        "rule": "train_loss",
        "rule_label": "lowest training loss",
        "selection_value": run.metrics["best"]["value"],
        "selection_reason": run.metrics["evaluated"]["selection_reason"],
    }
    assert "no validation" in run.metrics["evaluated"]["selection_reason"]
    assert run.metrics["split_sizes"] == {"train": 1, "val": 0, "test": 1}
    assert run.metrics["fgd_windows"] >= 2
    # The demo takes last 6 s: the BEAT code's BeatAlign only looks from 10 s on.
    (skipped,) = run.metrics["skipped"]
    assert skipped["metrics"] == ["beat_align_beat2022"] and "10 s" in skipped["reason"]
    assert run.metrics["beat_align_beat2022"] is None


@pytest.mark.slow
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


@pytest.mark.slow
def test_fine_tuning_starts_from_the_active_run(labelled, django_capture_on_commit_callbacks):
    semantic, emotion = labelled
    first = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    second = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1, fine_tune=True)
    assert second.init_from == first and second.status == "done", second.error
    assert not second.is_active
    model_run_activate(run=second)
    first.refresh_from_db()
    assert not first.is_active and ModelRun.objects.get(pk=second.pk).is_active


@pytest.mark.slow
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


@pytest.mark.slow
def test_the_run_page_states_its_data_directions_and_curves(
    labelled, client, django_capture_on_commit_callbacks
):
    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=2)
    client.force_login(make_rater("boss", staff=True))
    html = client.get(reverse("runs:run_detail", args=[run.pk])).content.decode()
    assert "Test metrics evaluated at epoch 2 of 2, lowest training loss" in html
    assert "semantic labels of <a" in html and ">sem</a>" in html
    assert "emotion labels of <a" in html and ">emo</a>" in html
    assert run.labels_hash in html and f">{run.labels_hash[:12]}</code>" in html
    assert 'data-train="1" data-val="0" data-test="1"' in html
    assert "The test split is one take" in html
    assert "chosen by training loss" in html
    for name in ("FGD ↓", "SRGR (÷ 0.165) ↑", "SRGR (÷ mean semantic score) ↑", "PCK ↑"):
        assert f"<td>{name}</td>" in html
    assert "<td>BeatAlign ↑</td>" in html and "<td>L1 diversity ≈</td>" in html
    assert "pooled over every labelled test frame" in html
    # The curves: two epochs of losses, axis labels and a legend.
    curves = html[html.index('id="run-curves"') :]
    curves = curves[: curves.index("</figure>")]
    assert 'aria-label="training curves per epoch"' in curves
    assert ">epoch</text>" in curves and "loss (Huber × weight)" in curves
    assert 'class="legend"' in curves and "train loss" in curves
    assert "evaluated: lowest training loss" in curves
    assert curves.count("<title>train loss, epoch") == 2
    listing = client.get(reverse("runs:run_list", args=["sem"])).content.decode()
    assert "epoch 2 of 2, lowest training loss" in listing


@pytest.fixture
def training_loss_rising(monkeypatch):
    """Make every step's reconstruction loss worse than the last, so that selection by training
    loss keeps epoch 1 while later epochs still train."""
    from core_model.camn import train as camn_train

    real = camn_train.train_step
    steps = []

    def worse_each_step(*args, **kwargs):
        losses = real(*args, **kwargs)
        steps.append(1)
        return {**losses, "rec": float(len(steps))}

    monkeypatch.setattr(camn_train, "train_step", worse_each_step)


def _download(response) -> bytes:
    assert response.status_code == 200, response.status_code
    return b"".join(response.streaming_content)


@pytest.mark.slow
def test_a_run_evaluated_at_its_best_epoch_can_be_evaluated_at_its_last_epoch_too(
    labelled, client, django_capture_on_commit_callbacks, training_loss_rising
):
    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=2)
    assert run.metrics["evaluated"]["epoch"] == 1 and run.metrics["evaluated"]["epochs"] == 2
    selected = dict(run.metrics)
    client.force_login(make_rater("boss", staff=True))
    detail = reverse("runs:run_detail", args=[run.pk])
    html = client.get(detail).content.decode()
    assert "Test metrics evaluated at epoch 1 of 2, lowest training loss" in html
    assert 'id="run-evaluate-last"' in html

    with django_capture_on_commit_callbacks(execute=True):
        response = client.post(reverse("runs:run_evaluate_last", args=[run.pk]))
    assert response.status_code == 302 and response.url == detail
    evaluation = run.evaluations.get()
    assert evaluation.status == "done", evaluation.error
    assert evaluation.metrics["evaluated"]["epoch"] == 2
    assert evaluation.metrics["evaluated"]["rule"] == "last"
    assert evaluation.metrics["evaluated"]["checkpoint"] == "epoch_0002.pt"
    run.refresh_from_db()
    assert run.metrics == selected  # the run's own numbers stay those of epoch 1

    html = client.get(detail).content.decode()
    assert f"Run {run.pk} at epoch 1 of 2, lowest training loss" in html
    assert f"Run {run.pk} at epoch 2 of 2, last epoch" in html
    assert 'id="run-evaluate-last"' not in html
    # Asking again changes nothing.
    with django_capture_on_commit_callbacks(execute=True):
        client.post(reverse("runs:run_evaluate_last", args=[run.pk]))
    assert run.evaluations.count() == 1

    model = Path(run.run_dir) / "model"
    stem = next(iter(run.metrics["takes"]))
    first = _download(client.get(reverse("runs:run_test_take", args=[run.pk, "selected", stem])))
    last = _download(client.get(reverse("runs:run_test_take", args=[run.pk, "last", stem])))
    assert first == (model / "test" / f"{stem}.bvh").read_bytes()
    assert last == (model / "test-last" / f"{stem}.bvh").read_bytes()
    assert first != last  # two checkpoints, two motions
    best = _download(client.get(reverse("runs:run_checkpoint", args=[run.pk, "selected"])))
    assert best == (model / "best.pt").read_bytes()
    newest = _download(client.get(reverse("runs:run_checkpoint", args=[run.pk, "last"])))
    assert newest == (model / "checkpoints" / "epoch_0002.pt").read_bytes()
    assert client.get(reverse("runs:run_checkpoint", args=[run.pk, "other"])).status_code == 404
    # Only the evaluated test takes: not another file of the run folder.
    other = reverse("runs:run_test_take", args=[run.pk, "selected", "..%2Fdata%2F" + stem])
    assert client.get(other).status_code == 404
    assert client.get(f"/runs/{run.pk}/test/selected/{stem}x.bvh").status_code == 404


@pytest.mark.slow
def test_a_run_whose_selected_checkpoint_is_its_last_is_not_evaluated_twice(
    labelled, django_capture_on_commit_callbacks
):
    from runs.services import model_run_evaluation_request

    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    with pytest.raises(ValueError, match="already come from its last epoch"):
        model_run_evaluation_request(run=run)
    assert not run.evaluations.exists()


@pytest.mark.slow
def test_a_take_without_semantic_labels_is_listed_as_skipped_and_still_counts_for_fgd(
    labelled, client, django_capture_on_commit_callbacks, tmp_path
):
    from core_model.camn.evaluation import run_test_metrics

    semantic, emotion = labelled
    run = _run(semantic, emotion, django_capture_on_commit_callbacks, epochs=1)
    stem = next(iter(run.metrics["takes"]))
    data = Path(run.run_dir) / "data"
    (data / f"{stem}.sem.npy").unlink()  # as for a take only the emotion project labelled
    metrics = run_test_metrics(
        model_dir=Path(run.run_dir) / "model", data_dir=data, out_dir=tmp_path / "again"
    )
    assert metrics["test_takes"] == 1 and metrics["takes"][stem]["semantic_labels"] is False
    assert metrics["fgd"] == pytest.approx(run.metrics["fgd"], rel=1e-6)
    assert metrics["pck"] == pytest.approx(run.metrics["pck"], rel=1e-9)
    assert metrics["srgr"] is None and metrics["srgr_mean"] is None
    assert metrics["counted"]["srgr"] == 0 and metrics["counted"]["pck"] == 1
    assert {
        "take": stem,
        "metrics": ["srgr", "srgr_mean"],
        "reason": "no semantic labels in the run's snapshot",
    } in metrics["skipped"]
    ModelRun.objects.filter(pk=run.pk).update(metrics=metrics)
    client.force_login(make_rater("boss", staff=True))
    html = client.get(reverse("runs:run_detail", args=[run.pk])).content.decode()
    assert (
        f"{stem} left out of srgr, srgr_mean: no semantic labels in the run&#x27;s snapshot" in html
    )


def test_the_start_form_offers_the_maintainers_recipe(labelled):
    from runs.forms import ModelRunForm

    semantic, _ = labelled
    choices = dict(ModelRunForm(project=semantic).fields["config"].choices)
    assert "beat_recipe" in choices
    assert "adversarial weight 0.5 after 40 warm-up epochs" in choices["beat_recipe"]


def test_fine_tuning_without_an_active_run_is_refused_on_the_page(labelled, client):
    client.force_login(make_rater("boss", staff=True))
    response = client.post(
        reverse("runs:run_list", args=["sem"]), {"config": "tiny", "start": "fine_tune"}
    )
    assert response.status_code == 200
    assert b"no active run to fine-tune from" in response.content
    assert not ModelRun.objects.exists()


def test_runs_go_to_the_queue_of_their_config_and_train_on_the_configured_device(
    settings, monkeypatch
):
    from runs import services, tasks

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
