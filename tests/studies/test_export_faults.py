"""export_study interrupted midway: the previous CSV stays whole, nothing half-written appears."""

from __future__ import annotations

import csv
import io

import pytest
from django.core.management import call_command

from tests.studies.factories import make_study

pytestmark = pytest.mark.django_db


def test_an_interrupted_study_export_keeps_the_previous_csv(label_project, tmp_path, monkeypatch):
    make_study(label_project, slug="s")
    out = tmp_path / "exports" / "ratings.csv"
    call_command("export_study", "s", str(out), stdout=io.StringIO())
    before = out.read_bytes()
    assert next(csv.reader(io.StringIO(before.decode())))[0] == "participant"

    def interrupted(study, handle):
        handle.write("participant,stimulus\nP1,")
        handle.flush()
        raise KeyboardInterrupt

    monkeypatch.setattr("studies.management.commands.export_study.study_export_csv", interrupted)
    with pytest.raises(KeyboardInterrupt):
        call_command("export_study", "s", str(out), stdout=io.StringIO())
    assert out.read_bytes() == before
    with pytest.raises(KeyboardInterrupt):
        call_command("export_study", "s", str(tmp_path / "exports" / "new.csv"))
    assert [p.name for p in out.parent.iterdir()] == ["ratings.csv"]
