"""URL path converters: database ids that never reach the database out of its range."""

from __future__ import annotations

from django.urls import register_converter
from django.urls.converters import get_converters

# The largest value a database integer column holds (SQLite's and PostgreSQL's bigint).
MAX_DATABASE_INT = 2**63 - 1


class DatabaseIdConverter:
    """``<id:name>``: a non-negative integer that fits a database column, else no match (404).

    Django's ``<int:…>`` accepts any number of digits; 9223372036854775808 then reaches the
    query and SQLite overflows ("Python int too large") or PostgreSQL refuses it: a 500.
    """

    regex = "[0-9]{1,19}"

    def to_python(self, value: str) -> int:
        number = int(value)
        if number > MAX_DATABASE_INT:
            raise ValueError(f"{value} is beyond the database's integer range")
        return number

    def to_url(self, value: int) -> str:
        return str(int(value))


def converters_register() -> None:
    """Register the project's converters (once; the root URLconf calls it first)."""
    if "id" not in get_converters():
        register_converter(DatabaseIdConverter, "id")
