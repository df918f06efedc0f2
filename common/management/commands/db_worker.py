"""manage.py db_worker: django-tasks-db's worker, which first recovers the executions (model
runs, evaluations, stimulus generations, import jobs: whatever the apps registered) a killed
worker left."""

from __future__ import annotations

from django_tasks_db.management.commands import db_worker

from common.worker_recovery import executions_recover_all


class Command(db_worker.Command):
    help = (
        "Run a database background worker; model runs, evaluations, stimulus generations and "
        "import jobs left running by a worker that stopped are first queued to resume (or "
        "failed after too many tries)."
    )

    def handle(self, *args, **options) -> None:
        for line in executions_recover_all():
            self.stdout.write(line)
        super().handle(*args, **options)
