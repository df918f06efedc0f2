"""CSV formula injection (OWASP): text cells a spreadsheet would run are quoted, in every CSV."""

from __future__ import annotations

import csv
import io

import pytest

from common.spreadsheet import FORMULA_START, csv_writer, spreadsheet_cell, spreadsheet_text

HOSTILE = [
    '=HYPERLINK("https://evil.example/?"&A1,"click")',
    "+1+cmd|' /C calc'!A0",
    "-2+3",
    "@SUM(1,2)",
    "\t=1+1",
    "\r=1+1",
]


@pytest.mark.parametrize("text", HOSTILE)
def test_a_cell_that_would_run_is_quoted_and_reads_back(text):
    assert spreadsheet_cell(text) == "'" + text
    assert spreadsheet_text(spreadsheet_cell(text)) == text


def test_plain_text_and_numbers_are_left_alone():
    for value in ("ann", "P12", "'quoted already", "", "1.5", 3, -2.5, None):
        assert spreadsheet_cell(value) == value
    assert spreadsheet_text("'plain") == "'plain"  # a quote before plain text stays
    assert set(FORMULA_START) == {"=", "+", "-", "@", "\t", "\r"}


def test_the_writer_quotes_every_hostile_cell_of_a_row():
    out = io.StringIO()
    csv_writer(out).writerow([*HOSTILE, "fine", -1])
    (row,) = csv.reader(io.StringIO(out.getvalue()))
    assert row[: len(HOSTILE)] == ["'" + text for text in HOSTILE]
    assert row[len(HOSTILE) :] == ["fine", "-1"]
