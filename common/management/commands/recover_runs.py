"""manage.py recover_runs [--stale-after SECONDS]: requeue or fail the model runs, their
evaluations, stimulus generations and import jobs whose worker stopped."""

from __future__ import annotations

from datetime import timedelta

from django.core.management.base import BaseCommand

from common.worker_recovery import STALE_AFTER, executions_recover_all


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
