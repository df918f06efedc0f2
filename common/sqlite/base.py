"""Django's SQLite backend, with write transactions serialised by an OS file lock.

SQLite lets one writer in at a time; the others wait in its busy handler, which sleeps in steps
of up to 100 ms and so turns a few milliseconds of waiting into long tail latencies when several
app-server processes autosave at once. Taking an exclusive flock() on a file beside the database
before BEGIN IMMEDIATE makes waiting writers queue in the kernel and wake as soon as the previous
writer commits. Readers (WAL) never take the lock. The wait is bounded by the same busy timeout
as SQLite's own ("database is locked" after it, which the app answers with a 503).
"""

from __future__ import annotations

import fcntl
import os
import threading

from django.db import OperationalError
from django.db.backends.sqlite3 import base

# Waiters that gave up but still sit in flock() (until the holder lets go), in this process.
# Past the cap a locked database is refused at once instead of parking yet another thread.
_MAX_GIVEN_UP = 16
_given_up_count = 0
_count_lock = threading.Lock()


def _flock_within(fd: int, timeout: float) -> bool:
    """Return True once fd holds the exclusive flock; False after `timeout` s (fd is then not ours)."""
    global _given_up_count
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        if _given_up_count >= _MAX_GIVEN_UP:
            os.close(fd)
            return False
    # flock() has no timeout: a helper thread waits in the kernel (so the writer still wakes the
    # moment the lock is free) and this thread gives up after `timeout`. A given-up waiter
    # releases the lock and closes fd as soon as it gets the lock.
    got = threading.Event()
    guard = threading.Lock()
    given_up = False

    def wait() -> None:
        global _given_up_count
        fcntl.flock(fd, fcntl.LOCK_EX)
        with guard:
            if given_up:
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
                with _count_lock:
                    _given_up_count -= 1
            else:
                got.set()

    threading.Thread(target=wait, name="sqlite-write-lock", daemon=True).start()
    if got.wait(timeout):
        return True
    with guard:
        if got.is_set():
            return True
        given_up = True
        with _count_lock:
            _given_up_count += 1
    return False


class DatabaseWrapper(base.DatabaseWrapper):
    _lock_fd: int | None = None

    def _lock_path(self) -> str | None:
        name = str(self.settings_dict["NAME"])
        if name == ":memory:" or name.startswith("file:"):
            return None
        return name + ".write-lock"

    def _start_transaction_under_autocommit(self) -> None:
        path = self._lock_path()
        if path is not None and self._lock_fd is None:
            # One open file per connection: flock() then queues threads of one process too.
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
            if not _flock_within(fd, float(self.settings_dict["OPTIONS"].get("timeout", 5))):
                # The same answer SQLite gives when its busy timeout runs out (a 503 upstream).
                raise OperationalError("database is locked")
            self._lock_fd = fd
        try:
            super()._start_transaction_under_autocommit()
        except BaseException:
            self._release_write_lock()
            raise

    def _release_write_lock(self) -> None:
        if self._lock_fd is not None:
            fd, self._lock_fd = self._lock_fd, None
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def _commit(self):
        try:
            return super()._commit()
        finally:
            self._release_write_lock()

    def _rollback(self):
        try:
            return super()._rollback()
        finally:
            self._release_write_lock()

    def _close(self):
        try:
            return super()._close()
        finally:
            self._release_write_lock()
