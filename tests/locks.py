"""Which rows a transaction holds locked, seen from a second PostgreSQL connection."""

from __future__ import annotations

import pytest
from django.db import connection

from tests.workers import shared_database_url


def postgres_only() -> None:
    """Skip the test unless it runs on PostgreSQL (SQLite locks the whole database)."""
    if connection.vendor != "postgresql":
        pytest.skip("PostgreSQL only: SQLite has no row locks")


def rows_locked(*instances) -> set:
    """Return those of the model instances whose rows another connection cannot lock now."""
    import psycopg

    locked = set()
    with psycopg.connect(shared_database_url(), autocommit=True) as other:
        for instance in instances:
            meta = instance._meta
            query = f'SELECT 1 FROM "{meta.db_table}" WHERE "{meta.pk.column}" = %s'
            try:
                with other.transaction():
                    other.execute(query + " FOR UPDATE NOWAIT", [instance.pk])
            except psycopg.errors.LockNotAvailable:
                locked.add(instance)
    return locked
