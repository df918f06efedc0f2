"""The SQLite backend queues writers on a file lock: no 'database is locked', no leaked lock,
and a writer gives up (OperationalError, answered 503 upstream) after the busy timeout."""

from __future__ import annotations

import threading

import pytest
from django.contrib.auth import get_user_model
from django.db import OperationalError, close_old_connections, connection, transaction

from common.sqlite import base as backend
from tests.busy import backend_write_lock, short_timeout

pytestmark = pytest.mark.django_db(transaction=True)

__all__ = ["short_timeout"]  # a fixture, used by name


def _sqlite_only():
    if connection.vendor != "sqlite":
        pytest.skip("SQLite only")


def test_many_threads_writing_at_once_all_commit():
    _sqlite_only()
    errors = []

    def writer(n: int) -> None:
        try:
            for i in range(5):
                with transaction.atomic():
                    get_user_model().objects.create(username=f"w{n}-{i}")
        except Exception as error:  # collected for the assertion below
            errors.append(error)
        finally:
            close_old_connections()

    threads = [threading.Thread(target=writer, args=(n,)) for n in range(12)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert get_user_model().objects.filter(username__startswith="w").count() == 60


def test_the_write_lock_is_released_after_commit_and_after_rollback():
    _sqlite_only()
    with transaction.atomic():
        get_user_model().objects.create(username="a")
        assert connection._lock_fd is not None
    assert connection._lock_fd is None
    with pytest.raises(RuntimeError), transaction.atomic():
        get_user_model().objects.create(username="b")
        raise RuntimeError("boom")
    assert connection._lock_fd is None
    assert not get_user_model().objects.filter(username="b").exists()


def test_a_writer_gives_up_on_a_held_write_lock_after_the_busy_timeout(short_timeout):
    _sqlite_only()
    before = backend._given_up_count
    with backend_write_lock():
        with pytest.raises(OperationalError, match="database is locked"), transaction.atomic():
            get_user_model().objects.create(username="late")
        assert connection._lock_fd is None
        assert backend._given_up_count == before + 1  # its waiter still sits in flock()
    # Once the lock is free the given-up waiter takes and drops it, and writes go through.
    with transaction.atomic():
        get_user_model().objects.create(username="later")
    for _ in range(100):
        if backend._given_up_count == before:
            break
        threading.Event().wait(0.01)
    assert backend._given_up_count == before
    assert list(get_user_model().objects.values_list("username", flat=True)) == ["later"]
