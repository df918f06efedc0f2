"""Model runs: CaMN retrained on a snapshot of a project's fused labels by the task worker."""

from __future__ import annotations

from django.db import models
from django.db.models import Q

from common.worker_recovery import WorkerExecution


class ModelRun(WorkerExecution):
    """A training run; its liveness fields (heartbeat, worker, attempts, interruptions) let a
    run whose worker was killed be told from a slow one (services.model_runs_recover)."""

    class Config(models.TextChoices):
        TINY = "tiny", "tiny (seconds on a CPU)"
        BEAT = "beat", "beat (the reference sizes, 16.4 M parameters)"
        BEAT_RECIPE = (
            "beat_recipe",
            "beat_recipe (the maintainer's recipe: adversarial weight 0.5 after 40 warm-up epochs)",
        )

    project = models.ForeignKey(
        "annotator.AnnotationProject", on_delete=models.CASCADE, related_name="model_runs"
    )
    emotion_project = models.ForeignKey(
        "annotator.AnnotationProject",
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="emotion_model_runs",
    )
    config = models.CharField(max_length=20, choices=Config.choices, default=Config.TINY)
    epochs = models.PositiveIntegerField(null=True, blank=True)
    init_from = models.ForeignKey(
        "self", null=True, blank=True, on_delete=models.SET_NULL, related_name="fine_tunes"
    )
    is_active = models.BooleanField(default=False)
    run_dir = models.CharField(max_length=500, blank=True)
    labels_hash = models.CharField(max_length=64, blank=True)
    progress = models.JSONField(default=dict, blank=True)
    metrics = models.JSONField(default=dict, blank=True)

    class Meta:
        ordering = ["-created_at"]
        constraints = [
            models.UniqueConstraint(
                fields=["project"], condition=Q(is_active=True), name="one_active_run_per_project"
            )
        ]

    def __str__(self) -> str:
        return f"run {self.pk} of {self.project_id} ({self.status})"


class ModelRunEvaluation(WorkerExecution):
    """A finished run's test-split metrics at another checkpoint than the one its own metrics
    come from (its last epoch), computed by the task worker when staff ask."""

    class Checkpoint(models.TextChoices):
        LAST = "last", "last epoch"

    run = models.ForeignKey(ModelRun, on_delete=models.CASCADE, related_name="evaluations")
    checkpoint = models.CharField(
        max_length=20, choices=Checkpoint.choices, default=Checkpoint.LAST
    )
    metrics = models.JSONField(default=dict, blank=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["run", "checkpoint"], name="one_evaluation_per_run_checkpoint"
            )
        ]

    def __str__(self) -> str:
        return (
            f"evaluation of run {self.run_id} at its {self.checkpoint} checkpoint ({self.status})"
        )
