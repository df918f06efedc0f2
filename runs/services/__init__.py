"""The runs app's writes: creating, training, evaluating and recovering model runs."""

from __future__ import annotations

from runs.services.model_runs import (
    MAX_RESUMES,
    TEST_FOLDERS,
    checkpoint_epoch,
    model_run_activate,
    model_run_create,
    model_run_enqueue,
    model_run_evaluation_enqueue,
    model_run_evaluation_execute,
    model_run_evaluation_request,
    model_run_evaluations_recover,
    model_run_execute,
    model_run_generate_take,
    model_run_take_check,
    model_runs_recover,
    selected_epoch,
    train_device,
)

__all__ = [
    "MAX_RESUMES",
    "TEST_FOLDERS",
    "checkpoint_epoch",
    "model_run_activate",
    "model_run_create",
    "model_run_enqueue",
    "model_run_evaluation_enqueue",
    "model_run_evaluation_execute",
    "model_run_evaluation_request",
    "model_run_evaluations_recover",
    "model_run_execute",
    "model_run_generate_take",
    "model_run_take_check",
    "model_runs_recover",
    "selected_epoch",
    "train_device",
]
