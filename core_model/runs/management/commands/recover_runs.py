"""manage.py recover_runs [--stale-after SECONDS]: requeue or fail the model runs, their
evaluations, stimulus generations and import jobs whose worker stopped."""

from __future__ import annotations

from datetime import timedelta

from django.core.management.base import BaseCommand

from config.worker_recovery import STALE_AFTER


def executions_recover_all(*, stale_after: timedelta = STALE_AFTER) -> list[str]:
    """Return one line per model run, evaluation, stimulus generation or import job whose
    worker had stopped (now requeued or failed)."""
    from annotator.services import import_jobs_recover
    from core_model.runs.services import model_run_evaluations_recover, model_runs_recover
    from studies.services import stimulus_generations_recover

    lines = [
        f"Model run {run.pk}: the worker had stopped; now {run.status}."
        for run in model_runs_recover(stale_after=stale_after)
    ]
    lines += [
        f"Evaluation {evaluation.pk} of model run {evaluation.run_id}: the worker had stopped; "
        f"now {evaluation.status}."
        for evaluation in model_run_evaluations_recover(stale_after=stale_after)
    ]
    lines += [
        f"Stimulus generation {generation.pk}: the worker had stopped; now {generation.status}."
        for generation in stimulus_generations_recover(stale_after=stale_after)
    ]
    lines += [
        f"Import job {job.pk}: the worker had stopped; now {job.status}."
        for job in import_jobs_recover(stale_after=stale_after)
    ]
    return lines


class Command(BaseCommand):
    help = (
        "Find model runs, evaluations, stimulus generations and import jobs whose worker "
        "stopped (its process is gone from this host, or its heartbeat is old) and queue them "
        "to resume (a run from its last checkpoint, an import after the takes already "
        "imported, the others from the start), or fail them."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument(
            "--stale-after",
            type=float,
            default=STALE_AFTER.total_seconds(),
            metavar="SECONDS",
            help="a heartbeat older than this means the worker stopped (default: %(default)s)",
        )

    def handle(self, *args, stale_after: float, **options) -> None:
        lines = executions_recover_all(stale_after=timedelta(seconds=stale_after))
        for line in lines:
            self.stdout.write(line)
        self.stdout.write(f"{len(lines)} execution(s) recovered.")
