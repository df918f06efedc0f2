"""The runs app's reads: a run's metrics, evaluations, checkpoints and test takes."""

from __future__ import annotations

from runs.selectors.model_runs import (
    EvaluationColumn,
    MetricRow,
    evaluated_text,
    metric_rows,
    run_checkpoint_file,
    run_columns,
    run_data_statement,
    run_evaluated,
    run_history,
    run_test_file,
    runs_overview,
)

__all__ = [
    "EvaluationColumn",
    "MetricRow",
    "evaluated_text",
    "metric_rows",
    "run_checkpoint_file",
    "run_columns",
    "run_data_statement",
    "run_evaluated",
    "run_history",
    "run_test_file",
    "runs_overview",
]
