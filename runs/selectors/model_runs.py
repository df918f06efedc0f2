"""Reads of model runs for their pages: what was evaluated, on which data, the curves, files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from core_model.camn.evaluation import METRICS, MetricDefinition, rule_label
from runs.models import ModelRun, ModelRunEvaluation
from runs.services import TEST_FOLDERS, checkpoint_epoch

SELECTED = "selected"
LAST = ModelRunEvaluation.Checkpoint.LAST


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_history(run: ModelRun) -> dict | None:
    """Return the run's history.json (losses and validation numbers per epoch), or None."""
    if not run.run_dir:
        return None
    return _read_json(Path(run.run_dir) / "model" / "history.json")


def run_evaluated(run: ModelRun) -> dict:
    """Return what the run's own metrics were computed at: epoch, epochs, rule and its words.

    Runs evaluated before this was recorded name only their best epoch and its rule.
    """
    evaluated = dict(run.metrics.get("evaluated") or {})
    if not evaluated and run.metrics.get("best"):
        best = run.metrics["best"]
        evaluated = {
            "checkpoint": "best.pt",
            "epoch": best.get("epoch"),
            "epochs": run.progress.get("epochs") or run.epochs,
            "rule": best.get("metric"),
            "selection_value": best.get("value"),
        }
    if evaluated:
        evaluated.setdefault("rule_label", rule_label(evaluated.get("rule")))
        evaluated["text"] = evaluated_text(evaluated)
    return evaluated


def evaluated_text(evaluated: dict) -> str:
    """Return "epoch 1 of 4, lowest validation FGD" for what an evaluation was computed at."""
    if not evaluated.get("epoch"):
        return "not evaluated"
    of = f" of {evaluated['epochs']}" if evaluated.get("epochs") else ""
    return f"epoch {evaluated['epoch']}{of}, {evaluated.get('rule_label') or 'unknown rule'}"


@dataclass
class EvaluationColumn:
    """One column of the run page's metrics table: a run evaluated at one checkpoint."""

    heading: str
    evaluated: dict
    metrics: dict
    status: str = ModelRunEvaluation.Status.DONE
    error: str = ""
    which: str = SELECTED
    run_id: int | None = None
    evaluation: ModelRunEvaluation | None = None
    downloads: list[str] = field(default_factory=list)


def run_columns(run: ModelRun, active: ModelRun | None) -> list[EvaluationColumn]:
    """Return the run's evaluations (its selected checkpoint, then its last epoch when asked
    for) and the active run's selected one, each labelled with its epoch and rule."""
    evaluated = run_evaluated(run)
    columns = [
        EvaluationColumn(
            heading=f"Run {run.pk} at {evaluated.get('text', 'its selected checkpoint')}",
            evaluated=evaluated,
            metrics=run.metrics,
            run_id=run.pk,
        )
    ]
    for evaluation in run.evaluations.order_by("created_at", "pk"):
        metrics = evaluation.metrics or {}
        other = dict(metrics.get("evaluated") or {})
        if other:
            other["text"] = evaluated_text(other)
        where = other.get("text") or f"its {evaluation.get_checkpoint_display()}"
        columns.append(
            EvaluationColumn(
                heading=f"Run {run.pk} at {where}",
                evaluated=other,
                metrics=metrics,
                status=evaluation.status,
                error=evaluation.error,
                which=evaluation.checkpoint,
                run_id=run.pk,
                evaluation=evaluation,
            )
        )
    if active is not None and active.pk != run.pk:
        theirs = run_evaluated(active)
        columns.append(
            EvaluationColumn(
                heading=f"Active run {active.pk} at {theirs.get('text', 'its checkpoint')}",
                evaluated=theirs,
                metrics=active.metrics,
                run_id=active.pk,
            )
        )
    return columns


@dataclass
class MetricRow:
    """One metric of the run page's table: its definition, a cell per column, ground truth."""

    definition: MetricDefinition
    cells: list[dict]
    ground_truth: float | None


def metric_rows(columns: list[EvaluationColumn]) -> list[MetricRow]:
    """Return a row per metric that any column has: value and n (takes, or FGD windows)."""
    rows = []
    for definition in METRICS:
        if not any(definition.key in column.metrics for column in columns):
            continue
        cells = []
        for column in columns:
            metrics = column.metrics
            if definition.key == "fgd":
                n, unit = metrics.get("fgd_windows"), "window"
            else:
                n, unit = (metrics.get("counted") or {}).get(definition.key), "take"
            cells.append({"value": metrics.get(definition.key), "n": n, "unit": unit})
        truth_key = definition.ground_truth_key
        truth = columns[0].metrics.get(truth_key) if truth_key else None
        rows.append(MetricRow(definition, cells, truth))
    return rows


def run_data_statement(run: ModelRun) -> dict:
    """Return which labels the run trained on (projects, snapshot hash, fusion), its split with
    the takes per part and its windows, and warnings about what the numbers can mean."""
    manifest = _read_json(Path(run.run_dir) / "data" / "manifest.json") if run.run_dir else None
    history = run_history(run) or {}
    projects = [
        {"slug": p.get("slug"), "kind": p.get("kind")} for p in (manifest or {}).get("projects", [])
    ] or [
        {"slug": project.slug, "kind": project.kind}
        for project in (run.project, run.emotion_project)
        if project is not None
    ]
    sizes = run.metrics.get("split_sizes") or history.get("takes") or {}
    warnings = []
    if sizes.get("test") == 1:
        warnings.append(
            "The test split is one take: every test metric describes that single take (n = 1) "
            "and says little about the model in general."
        )
    elif sizes and not sizes.get("test"):
        warnings.append("The test split is empty: the run has no test metrics.")
    if sizes and not sizes.get("val"):
        warnings.append(
            "There is no validation take: the checkpoint was chosen by training loss, "
            "which favours the epoch that fits the training takes best."
        )
    return {
        "projects": projects,
        "labels_hash": run.labels_hash,
        "fusion_mode": (manifest or {}).get("mode"),
        "fps": (manifest or {}).get("fps"),
        "exported_takes": len((manifest or {}).get("takes") or {}) or None,
        "split_sizes": sizes,
        "windows": history.get("windows") or {},
        "dropped_static_windows": history.get("dropped_static_windows") or {},
        "selection_reason": history.get("selection_reason", ""),
        "warnings": warnings,
    }


def run_checkpoint_file(run: ModelRun, which: str) -> Path | None:
    """Return the run's checkpoint file: the one its metrics came from, or its last epoch's."""
    if not run.run_dir:
        return None
    model = Path(run.run_dir) / "model"
    path: Path | None
    if which == SELECTED:
        name = run_evaluated(run).get("checkpoint") or "best.pt"
        path = model / name if name == "best.pt" else model / "checkpoints" / name
    elif which == LAST:
        epoch = checkpoint_epoch(run)
        path = model / "checkpoints" / f"epoch_{epoch:04d}.pt" if epoch is not None else None
    else:
        return None
    return path if path is not None and path.is_file() else None


def run_test_file(run: ModelRun, which: str, stem: str) -> Path | None:
    """Return a generated test take (BVH) of one of the run's evaluations, or None."""
    if which == SELECTED:
        metrics = run.metrics
    elif which == LAST:
        evaluation = run.evaluations.filter(checkpoint=which).first()
        metrics = evaluation.metrics if evaluation is not None else {}
    else:
        return None
    if not run.run_dir or stem not in (metrics.get("takes") or {}):
        return None
    path = Path(run.run_dir) / "model" / TEST_FOLDERS[which] / f"{stem}.bvh"
    return path if path.is_file() else None


def runs_overview(project) -> list[ModelRun]:
    """Return the project's runs, each with `evaluated` (epoch, rule, text) for the list."""
    runs = list(ModelRun.objects.filter(project=project).select_related("init_from"))
    for run in runs:
        run.evaluated = run_evaluated(run)  # type: ignore[attr-defined]
    return runs
