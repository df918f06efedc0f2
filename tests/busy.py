"""Helpers of the busy-database tests: hold the write lock from outside, a short lock timeout."""

from __future__ import annotations

import contextlib
import fcntl
import os
import sqlite3

import pytest
from django.db import connection

from common.busy import RETRY_AFTER_S


@pytest.fixture
def short_timeout():
    """Make this process's database connection give up on a lock after 0.3 s (not 20 s)."""
    if connection.vendor != "sqlite":
        pytest.skip("SQLite only")
    options = connection.settings_dict["OPTIONS"]
    saved = options.get("timeout")
    options["timeout"] = 0.3
    connection.close()
    yield
    options["timeout"] = saved
    connection.close()


@contextlib.contextmanager
def sqlite_write_lock(path: str | None = None):
    """Hold SQLite's own write lock from another connection (as a process without our backend)."""
    other = sqlite3.connect(path or connection.settings_dict["NAME"], isolation_level=None)
    other.execute("BEGIN IMMEDIATE")
    try:
        yield
    finally:
        other.rollback()
        other.close()


@contextlib.contextmanager
def backend_write_lock(path: str | None = None):
    """Hold the flock our backend's writers queue on (as a long transaction elsewhere would)."""
    name = path or connection.settings_dict["NAME"]
    fd = os.open(f"{name}.write-lock", os.O_RDWR | os.O_CREAT, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def assert_busy(response, *, json_body: bool = True) -> None:
    """Assert a 503 with Retry-After and the error envelope (code busy) or the busy page."""
    assert response.status_code == 503, response.content[:500]
    assert response["Retry-After"] == str(RETRY_AFTER_S)
    if json_body:
        assert response.json()["error"]["code"] == "busy"
    else:
        assert b"The server is busy" in response.content
