"""CSV that a spreadsheet opens as data: OWASP's rule against formula (CSV) injection.

A cell beginning with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return is run as a formula
by Excel, LibreOffice and Google Sheets (``=HYPERLINK(…)`` typed as a Prolific id, a keyword or a
username becomes a link, or worse, in the researcher's spreadsheet). Every CSV the app writes
goes through ``csv_writer``, which prefixes such text cells with a single quote; numbers the app
itself writes are left alone (they are not text someone typed). ``spreadsheet_text`` undoes the
prefix for the app's own readers.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from typing import Any

FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_cell(value: Any) -> Any:
    """Return a text value a spreadsheet will not run (a quote before a formula's first
    character); anything that is not text unchanged."""
    if isinstance(value, str) and value.startswith(FORMULA_START):
        return "'" + value
    return value


def spreadsheet_text(cell: str) -> str:
    """Return a cell as it was before spreadsheet_cell quoted it."""
    if cell.startswith("'") and cell[1:].startswith(FORMULA_START):
        return cell[1:]
    return cell


class SpreadsheetSafeWriter:
    """A csv.writer whose rows pass through spreadsheet_cell."""

    def __init__(self, out, **options: Any) -> None:
        self._writer = csv.writer(out, **options)

    def writerow(self, row: Iterable[Any]) -> Any:
        """Return what csv.writer.writerow returns, for the row with its text cells made safe."""
        return self._writer.writerow([spreadsheet_cell(value) for value in row])


def csv_writer(out, **options: Any) -> SpreadsheetSafeWriter:
    """Return a CSV writer on ``out`` (csv.writer's options) that neutralises formula cells."""
    return SpreadsheetSafeWriter(out, **options)
