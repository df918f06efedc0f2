"""Writes of model runs: create and enqueue, execute (snapshot, train, evaluate), activate, recover."""

from __future__ import annotations

import json
import logging
import re
import shutil
import time
import traceback
import uuid
from datetime import timedelta
from pathlib import Path

from django.conf import settings
from django.db import transaction
from django.utils import timezone

from annotator.models import AnnotationProject
from annotator.services import labels_export
from common.worker_recovery import (
    STALE_AFTER,
    execution_claim,
    execution_running,
    executions_recover,
)
from runs.models import ModelRun, ModelRunEvaluation

logger = logging.getLogger(__name__)
# Live progress is written at most this often (the training loop reports every step); a
# thread beats besides (common.worker_recovery), as snapshot and evaluation report nothing.
PROGRESS_INTERVAL_S = 1.0
# A run whose worker stopped is resumed from its last checkpoint at most this many times.
MAX_RESUMES = 2
TASK_PATH = "runs.tasks.model_run_train"
EVALUATION_TASK_PATH = "runs.tasks.model_run_evaluate"
# Where an evaluation writes the test takes it generated, inside the run's model folder.
TEST_FOLDERS = {"selected": "test", ModelRunEvaluation.Checkpoint.LAST: "test-last"}


def _run_queue(config: str) -> str:
    return settings.GESTURELAB_RUN_QUEUES.get(config, "default")


def model_run_enqueue(*, run_id: int, config: str) -> None:
    """Queue the training task on the queue for the run's config (settings.GESTURELAB_RUN_QUEUES).

    A lab routes beat-config runs to workers on GPU hosts (`db_worker --queue-name gpu`).
    """
    from runs.tasks import model_run_train

    model_run_train.using(queue_name=_run_queue(config)).enqueue(run_id=run_id)


def model_run_evaluation_enqueue(*, evaluation_id: int, config: str) -> None:
    """Queue an evaluation task on the queue of its run's config (the workers that trained it)."""
    from runs.tasks import model_run_evaluate

    model_run_evaluate.using(queue_name=_run_queue(config)).enqueue(evaluation_id=evaluation_id)


def train_device() -> str:
    """Return the torch device this worker trains on: GESTURELAB_TRAIN_DEVICE, "auto" = CUDA if any."""
    wanted = settings.GESTURELAB_TRAIN_DEVICE
    if wanted != "auto":
        return wanted
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


_CHECKPOINT = re.compile(r"epoch_(\d+)\.pt")


def model_run_create(
    *,
    project: AnnotationProject,
    user=None,
    config: str = "tiny",
    epochs: int | None = None,
    fine_tune: bool = False,
    emotion_project: AnnotationProject | None = None,
) -> ModelRun:
    """Return a queued run (fine-tuned from the active run when asked), enqueued on commit."""
    if project.kind != AnnotationProject.Kind.SEMANTIC:
        raise ValueError("a model run trains on a semantic project's labels")
    if emotion_project is not None and emotion_project.kind != AnnotationProject.Kind.EMOTION:
        raise ValueError("the emotion labels must come from an emotion project")
    init_from = None
    if fine_tune:
        init_from = ModelRun.objects.filter(project=project, is_active=True).first()
        if init_from is None:
            raise ValueError("there is no active run to fine-tune from")
    with transaction.atomic():
        run = ModelRun.objects.create(
            project=project,
            emotion_project=emotion_project,
            config=config,
            epochs=epochs,
            init_from=init_from,
            created_by=user,
        )
        run.run_dir = str(Path(settings.VAR_DIR) / "runs" / f"run-{run.pk:05d}")
        run.save(update_fields=["run_dir"])
        transaction.on_commit(lambda: model_run_enqueue(run_id=run.pk, config=run.config))
    return run


def _progress_recorder(run: ModelRun, attempt: int):
    last = [0.0]

    def record(event: dict) -> None:
        now = time.monotonic()
        if event.get("event") == "step" and now - last[0] < PROGRESS_INTERVAL_S:
            return
        last[0] = now
        progress = {
            key: event.get(key) for key in ("epoch", "epochs", "step", "steps", "eta_seconds")
        }
        progress["losses"] = {k: float(v) for k, v in (event.get("losses") or {}).items()}
        if event.get("val"):
            progress["val"] = event["val"]
        stamp = timezone.now()
        progress["updated_at"] = stamp.isoformat()
        ModelRun.objects.filter(pk=run.pk, attempts=attempt).update(
            progress=progress, heartbeat_at=stamp
        )

    return record


def checkpoint_epoch(run: ModelRun) -> int | None:
    """Return the epoch of the run's newest checkpoint, or None before the first one."""
    folder = Path(run.run_dir) / "model" / "checkpoints"
    found = [
        int(m.group(1)) for p in folder.glob("epoch_*.pt") if (m := _CHECKPOINT.fullmatch(p.name))
    ]
    return max(found) if found else None


def _resume_noted(run: ModelRun) -> dict:
    """Return the interruptions with the checkpoint the next execution resumes from noted."""
    resumed_from = checkpoint_epoch(run)
    interruptions = run.interruptions
    if interruptions and resumed_from is not None:
        interruptions = [
            *interruptions[:-1],
            {**interruptions[-1], "resumed_from_epoch": resumed_from},
        ]
    return {"interruptions": interruptions}


def model_run_execute(*, run_id: int) -> ModelRun:
    """Return the run after snapshotting the labels, training and evaluating it on the test split.

    A failure records the error and leaves the project's active run as it was. A run that
    is not queued (finished, or taken by another execution) is returned untouched; a resumed
    run continues from its newest checkpoint.
    """
    from core_model.camn.evaluation import run_test_metrics
    from core_model.camn.train import train

    claimed = execution_claim(
        ModelRun.objects.select_related("project", "emotion_project", "init_from"),
        run_id,
        changes=_resume_noted,
    )
    if claimed is None:
        logger.warning("model run %s is not queued; not executing it again", run_id)
        return ModelRun.objects.get(pk=run_id)
    run, attempt = claimed
    run_dir = Path(run.run_dir)
    with execution_running(run, attempt) as current:
        try:
            data_dir = run_dir / "data"
            if not (data_dir / "manifest.json").is_file():
                # A snapshot a killed worker left half-written is never reused.
                for partial in run_dir.glob(f".{data_dir.name}.partial-*"):
                    shutil.rmtree(partial, ignore_errors=True)
                projects = [run.project] + ([run.emotion_project] if run.emotion_project else [])
                manifest = labels_export(projects=projects, out_dir=data_dir, with_media=True)
            else:
                manifest = json.loads((data_dir / "manifest.json").read_text())
            current.update(labels_hash=manifest["content_hash"])
            init = Path(run.init_from.run_dir) / "model" if run.init_from else None
            summary = train(
                run.config,
                data_dir,
                run_dir / "model",
                epochs=run.epochs,
                resume=checkpoint_epoch(run) is not None,
                init=init,
                on_progress=_progress_recorder(run, attempt),
                progress_bar=False,
                device=train_device(),
                log=lambda message: logger.info("run %s: %s", run.pk, message),
            )
            metrics = run_test_metrics(model_dir=run_dir / "model", data_dir=data_dir)
            metrics["best"] = summary.get("best")
            finished = current.filter(status=ModelRun.Status.RUNNING).update(
                status=ModelRun.Status.DONE, metrics=metrics, finished_at=timezone.now()
            )
            if (
                finished
                and not ModelRun.objects.filter(project=run.project_id, is_active=True).exists()
            ):
                # A project's first finished run becomes its model; later ones wait for staff.
                model_run_activate(run=ModelRun.objects.get(pk=run.pk))
        except Exception as error:  # the run page shows the failure; the active run stays
            logger.exception("model run %s failed", run.pk)
            current.update(
                status=ModelRun.Status.FAILED,
                error=f"{type(error).__name__}: {error}\n\n{traceback.format_exc(limit=8)}",
                finished_at=timezone.now(),
            )
    run.refresh_from_db()
    return run


def model_runs_recover(*, stale_after: timedelta = STALE_AFTER) -> list[ModelRun]:
    """Return the running runs whose worker stopped, each queued to resume or marked failed.

    A worker has stopped when its process is gone from this host or its heartbeat is older
    than stale_after. The run resumes from its newest checkpoint up to MAX_RESUMES times,
    then fails with the reason; no project's active run changes.
    """
    return executions_recover(
        rows=ModelRun.objects.all(),
        task_path=TASK_PATH,
        id_kwarg="run_id",
        activity="training",
        noun="run",
        max_resumes=MAX_RESUMES,
        requeue=lambda pk: model_run_enqueue(
            run_id=pk, config=ModelRun.objects.values_list("config", flat=True).get(pk=pk)
        ),
        details=lambda run: {
            "epoch": run.progress.get("epoch"),
            "checkpoint_epoch": checkpoint_epoch(run),
        },
        stale_after=stale_after,
    )


def model_run_activate(*, run: ModelRun) -> ModelRun:
    """Return the run made the project's active model (only a finished run can be)."""
    if run.status != ModelRun.Status.DONE:
        raise ValueError("only a finished run can be made active")
    with transaction.atomic():
        ModelRun.objects.select_for_update().filter(project=run.project_id, is_active=True).update(
            is_active=False
        )
        ModelRun.objects.filter(pk=run.pk).update(is_active=True)
    run.refresh_from_db()
    return run


def model_run_take_check(*, run: ModelRun, stem: str) -> None:
    """Raise ValueError unless the run has finished and its snapshot holds the take."""
    if run.status != ModelRun.Status.DONE:
        raise ValueError(f"run {run.pk} has not finished training")
    if not (Path(run.run_dir) / "data" / f"{stem}.bvh").is_file():
        raise ValueError(f"the take {stem} is not in run {run.pk}'s training snapshot")


def model_run_generate_take(*, run: ModelRun, stem: str) -> Path:
    """Return a BVH of the whole take generated by the run's model (made once, then reused).

    Inference: call it from the task worker, never inside a web request.
    """
    from core_model.camn.generate import generate_take

    model_run_take_check(run=run, stem=stem)
    out = Path(run.run_dir) / "generated" / f"{stem}.bvh"
    if not out.is_file():
        # Its own partial file: two workers may generate the same take at once.
        partial = out.with_name(f".{stem}.{uuid.uuid4().hex[:8]}.partial.bvh")
        try:
            generate_take(
                Path(run.run_dir) / "model",
                stem,
                partial,
                data_dir=Path(run.run_dir) / "data",
                fps="take",
            )
            partial.replace(out)
        finally:
            partial.unlink(missing_ok=True)
    return out


def selected_epoch(run: ModelRun) -> int | None:
    """Return the epoch of the checkpoint the run's own metrics were computed at."""
    evaluated = run.metrics.get("evaluated") or {}
    best = run.metrics.get("best") or {}
    return evaluated.get("epoch") or best.get("epoch")


def model_run_evaluation_request(*, run: ModelRun, user=None) -> ModelRunEvaluation:
    """Return the run's evaluation at its last epoch, queued on commit (a failed one again).

    ValueError when the run has not finished, has no checkpoint, is already evaluated there
    (its selected checkpoint is the last epoch's), or that evaluation is queued or done.
    """
    if run.status != ModelRun.Status.DONE:
        raise ValueError("only a finished run can be evaluated at another checkpoint")
    last = checkpoint_epoch(run)
    if last is None:
        raise ValueError(f"run {run.pk} has no checkpoint in its folder")
    if last == selected_epoch(run):
        raise ValueError(
            f"run {run.pk}'s metrics already come from its last epoch ({last}): "
            "the selection rule picked it"
        )
    with transaction.atomic():
        evaluation, created = ModelRunEvaluation.objects.select_for_update().get_or_create(
            run=run,
            checkpoint=ModelRunEvaluation.Checkpoint.LAST,
            defaults={"created_by": user},
        )
        if not created:
            if evaluation.status != ModelRunEvaluation.Status.FAILED:
                raise ValueError(
                    f"run {run.pk}'s evaluation at its last epoch is {evaluation.status} already"
                )
            ModelRunEvaluation.objects.filter(pk=evaluation.pk).update(
                status=ModelRunEvaluation.Status.QUEUED, error="", finished_at=None
            )
            evaluation.refresh_from_db()
        transaction.on_commit(
            lambda: model_run_evaluation_enqueue(evaluation_id=evaluation.pk, config=run.config)
        )
    return evaluation


def model_run_evaluation_execute(*, evaluation_id: int) -> ModelRunEvaluation:
    """Return the evaluation after generating and scoring the test split at its checkpoint.

    A failure records the error; the run's own metrics never change.
    """
    from core_model.camn.evaluation import run_test_metrics
    from core_model.camn.train import latest_checkpoint

    claimed = execution_claim(ModelRunEvaluation.objects.select_related("run"), evaluation_id)
    if claimed is None:
        logger.warning("evaluation %s is not queued; not executing it again", evaluation_id)
        return ModelRunEvaluation.objects.get(pk=evaluation_id)
    evaluation, attempt = claimed
    model_dir = Path(evaluation.run.run_dir) / "model"
    with execution_running(evaluation, attempt) as current:
        try:
            checkpoint = latest_checkpoint(model_dir)
            if checkpoint is None:
                raise ValueError(f"{model_dir}: no checkpoint to evaluate")
            metrics = run_test_metrics(
                model_dir=model_dir,
                data_dir=Path(evaluation.run.run_dir) / "data",
                checkpoint=checkpoint,
                out_dir=model_dir / TEST_FOLDERS[evaluation.checkpoint],
            )
            current.filter(status=ModelRunEvaluation.Status.RUNNING).update(
                status=ModelRunEvaluation.Status.DONE, metrics=metrics, finished_at=timezone.now()
            )
        except Exception as error:  # the run page shows the failure
            logger.exception("evaluation %s failed", evaluation.pk)
            current.update(
                status=ModelRunEvaluation.Status.FAILED,
                error=f"{type(error).__name__}: {error}\n\n{traceback.format_exc(limit=8)}",
                finished_at=timezone.now(),
            )
    evaluation.refresh_from_db()
    return evaluation


def model_run_evaluations_recover(
    *, stale_after: timedelta = STALE_AFTER
) -> list[ModelRunEvaluation]:
    """Return the running evaluations whose worker stopped, each queued again or failed."""
    return executions_recover(
        rows=ModelRunEvaluation.objects.select_related("run"),
        task_path=EVALUATION_TASK_PATH,
        id_kwarg="evaluation_id",
        activity="evaluation",
        noun="evaluation",
        max_resumes=MAX_RESUMES,
        requeue=lambda pk: model_run_evaluation_enqueue(
            evaluation_id=pk,
            config=ModelRun.objects.values_list("config", flat=True).get(evaluations=pk),
        ),
        stale_after=stale_after,
    )
