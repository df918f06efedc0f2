"""Background executions that outlive their worker: who runs them, heartbeat, and recovery.

A task worker that is killed (SIGKILL, out of memory, the machine restarted) records no
exception: django-tasks-db leaves its task row RUNNING and the execution's own row (a model
run, an import job) stays running. Such a row inherits `WorkerExecution`: while it executes,
it records its worker as host:pid and keeps a heartbeat; `executions_recover` finds the rows
whose worker is gone and queues them again (each attempt numbered) or marks them failed.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import datetime, timedelta
from typing import Any, TypeVar

from django.apps import apps
from django.conf import settings
from django.db import connection, models, transaction
from django.db.models import QuerySet
from django.utils import timezone
from django_tasks.base import TaskResultStatus

logger = logging.getLogger(__name__)
# A thread refreshes the heartbeat this often while the worker executes (besides progress) ...
HEARTBEAT_INTERVAL_S = 10.0
# ... so a running execution whose heartbeat is older than this has lost its worker.
STALE_AFTER = timedelta(minutes=5)
# Executions this process is running now (a worker restarted under the same pid is not one).
_EXECUTING: set[tuple[str, int]] = set()


class WorkerStopped(Exception):
    """The worker executing a task stopped before it finished (recorded on its task row)."""


class WorkerExecution(models.Model):
    """An execution a task worker runs: its status and times, who asked for it, the error that
    failed it, and its liveness (heartbeat, worker, attempts, the interruptions it survived)."""

    class Status(models.TextChoices):
        QUEUED = "queued", "Queued"
        RUNNING = "running", "Running"
        DONE = "done", "Done"
        FAILED = "failed", "Failed"

    status = models.CharField(max_length=20, choices=Status.choices, default=Status.QUEUED)
    error = models.TextField(blank=True)
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL
    )
    created_at = models.DateTimeField(auto_now_add=True)
    started_at = models.DateTimeField(null=True, blank=True)
    finished_at = models.DateTimeField(null=True, blank=True)
    heartbeat_at = models.DateTimeField(null=True, blank=True)
    worker = models.CharField(max_length=200, blank=True)
    attempts = models.PositiveIntegerField(default=0)
    interruptions = models.JSONField(default=list, blank=True)

    class Meta:
        abstract = True


# A concrete execution model (ImportJob, ModelRun, …): what the helpers below hand back.
E = TypeVar("E", bound=WorkerExecution)


def worker_name() -> str:
    """Return this process's identity as a worker (host:pid)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _key(execution: WorkerExecution) -> tuple[str, int]:
    return (execution._meta.label, execution.pk)


def worker_is_gone(execution: WorkerExecution) -> bool:
    """Return whether the execution's worker process is certainly not running (same host, no pid)."""
    host, _, pid = execution.worker.rpartition(":")
    if os.name != "posix" or host != socket.gethostname() or not pid.isdigit():
        return False
    if int(pid) == os.getpid():
        return _key(execution) not in _EXECUTING
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # someone else's process holds the pid now: leave it to the heartbeat
        return False
    return False


def last_heard(execution: WorkerExecution) -> datetime | None:
    """Return when the execution's worker last reported (its heartbeat, else its start)."""
    return execution.heartbeat_at or execution.started_at


def execution_is_stale(execution: WorkerExecution, *, stale_after: timedelta = STALE_AFTER) -> bool:
    """Return whether a running execution's heartbeat is older than stale_after (for its page)."""
    beat = last_heard(execution)
    running = execution.status == type(execution).Status.RUNNING
    return running and (beat is None or timezone.now() - beat > stale_after)


class Heartbeat:
    """Refreshes heartbeat_at of the rows (one attempt's) from a thread while it runs."""

    def __init__(self, rows: QuerySet, name: str) -> None:
        self.rows = rows
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._beat, name=f"{name}-heartbeat", daemon=True)

    def _beat(self) -> None:
        try:
            while not self.stopped.wait(HEARTBEAT_INTERVAL_S):
                self.rows.update(heartbeat_at=timezone.now())
        except Exception:  # a missed beat only makes the execution look stale sooner
            logger.exception("%s stopped", self.thread.name)
        finally:
            connection.close()

    def __enter__(self) -> Heartbeat:
        # Inside a transaction (the immediate backend in tests) the row is not yet visible to
        # another connection; the execution's progress writes beat there instead.
        if not connection.in_atomic_block:
            self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stopped.set()
        if self.thread.is_alive():
            self.thread.join()


def execution_claim(
    rows: QuerySet[E], pk: int, *, changes: Callable[[E], dict] | None = None
) -> tuple[E, int] | None:
    """Return the queued row marked running under this worker with its attempt number, or None.

    changes(row) gives further fields to write in the same update.
    """
    model = rows.model
    with transaction.atomic():
        # Only the row itself: PostgreSQL cannot lock the nullable side of a select_related join.
        execution = rows.select_for_update(of=("self",)).get(pk=pk)
        if execution.status != model.Status.QUEUED:
            return None
        attempt = execution.attempts + 1
        now = timezone.now()
        model.objects.filter(pk=pk).update(
            status=model.Status.RUNNING,
            started_at=execution.started_at or now,
            error="",
            attempts=attempt,
            worker=worker_name(),
            heartbeat_at=now,
            **(changes(execution) if changes else {}),
        )
    execution.refresh_from_db()
    return execution, attempt


@contextmanager
def execution_running(execution: WorkerExecution, attempt: int) -> Iterator[QuerySet]:
    """Yield the rows of this attempt (writes through it stop once the row is requeued) while
    this process counts as executing it and a thread keeps its heartbeat."""
    current = type(execution).objects.filter(pk=execution.pk, attempts=attempt)
    key = _key(execution)
    _EXECUTING.add(key)
    try:
        with Heartbeat(current, name=f"{execution._meta.model_name}-{execution.pk}"):
            yield current
    finally:
        _EXECUTING.discard(key)


def orphaned_task_results_fail(*, task_path: str, id_kwarg: str, pk: int, reason: str) -> int:
    """Return how many task rows for this execution left running by a dead worker were failed."""
    if not apps.is_installed("django_tasks_db"):
        return 0
    from django_tasks_db.models import DBTaskResult

    rows = [
        row
        for row in DBTaskResult.objects.select_for_update().filter(
            task_path=task_path, status=TaskResultStatus.RUNNING
        )
        if (row.args_kwargs.get("kwargs") or {}).get(id_kwarg) == pk
    ]
    for row in rows:
        row.status = TaskResultStatus.FAILED
        row.finished_at = timezone.now()
        row.exception_class_path = f"{WorkerStopped.__module__}.{WorkerStopped.__qualname__}"
        row.traceback = f"{WorkerStopped.__qualname__}: {reason}\n"
        row.save(update_fields=["status", "finished_at", "exception_class_path", "traceback"])
    return len(rows)


def executions_recover(
    *,
    rows: QuerySet[E],
    task_path: str,
    id_kwarg: str,
    activity: str,
    noun: str,
    max_resumes: int,
    requeue: Callable[[int], object],
    details: Callable[[E], dict] | None = None,
    on_fail: Callable[[E], None] | None = None,
    stale_after: timedelta = STALE_AFTER,
) -> list[E]:
    """Return the running rows whose worker stopped, each queued again or marked failed.

    A worker has stopped when its process is gone from this host or its heartbeat is older
    than stale_after. Its task row is marked failed (WorkerStopped) and the stop noted in
    interruptions (with details(row)); the row is queued again, requeue(pk) called on commit,
    unless it was resumed max_resumes times already: then it fails with the reason "the worker
    stopped during {activity}" and on_fail(row) is called on commit.
    """
    model = rows.model
    cutoff = timezone.now() - stale_after
    recovered = []
    for execution in rows.filter(status=model.Status.RUNNING):
        beat = last_heard(execution)
        if not (beat is None or beat < cutoff or worker_is_gone(execution)):
            continue
        with transaction.atomic():
            if not (
                model.objects.select_for_update()
                .filter(pk=execution.pk, status=model.Status.RUNNING, attempts=execution.attempts)
                .exists()
            ):
                continue  # it finished, or another recovery took it, in the meantime
            now = timezone.now()
            reason = f"the worker stopped during {activity} (attempt {execution.attempts})"
            orphaned_task_results_fail(
                task_path=task_path, id_kwarg=id_kwarg, pk=execution.pk, reason=reason
            )
            interruptions = [
                *execution.interruptions,
                {
                    "attempt": execution.attempts,
                    "noticed_at": now.isoformat(),
                    "last_heartbeat": beat.isoformat() if beat else None,
                    "worker": execution.worker,
                    **(details(execution) if details else {}),
                },
            ]
            if len(interruptions) > max_resumes:
                model.objects.filter(pk=execution.pk).update(
                    status=model.Status.FAILED,
                    interruptions=interruptions,
                    error=(
                        f"The worker stopped during {activity} (attempt {execution.attempts}); "
                        f"the {noun} had been resumed {max_resumes} times already, so it was "
                        "not resumed again."
                    ),
                    finished_at=now,
                )
                if on_fail is not None:
                    transaction.on_commit(lambda row=execution: on_fail(row))
                logger.warning("%s %s failed: %s", noun, execution.pk, reason)
            else:
                model.objects.filter(pk=execution.pk).update(
                    status=model.Status.QUEUED, interruptions=interruptions
                )
                transaction.on_commit(lambda pk=execution.pk: requeue(pk))
                logger.warning("%s %s queued to resume: %s", noun, execution.pk, reason)
        recovered.append(model.objects.get(pk=execution.pk))
    return recovered


# What each app recovers, registered from its AppConfig.ready(): a function that recovers its
# executions and a line describing one of them (so common imports no app). Keyed by the
# recovery function: registering it again (ready() run twice) replaces its describer, since
# each ready() makes a new lambda that no equality check would recognise.
_RECOVERERS: dict[Callable[..., list], Callable[[Any], str]] = {}


def recoverer_register(recover: Callable[..., list], describe: Callable[[Any], str]) -> None:
    """Register an app's recovery (called with stale_after=) and how to describe a row."""
    _RECOVERERS[recover] = describe


def executions_recover_all(*, stale_after: timedelta = STALE_AFTER) -> list[str]:
    """Return one line per execution of any registered app whose worker had stopped (each now
    requeued or failed)."""
    return [
        describe(row)
        for recover, describe in _RECOVERERS.items()
        for row in recover(stale_after=stale_after)
    ]
