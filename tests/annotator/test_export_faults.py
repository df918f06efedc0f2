"""An interrupted export (an error or Ctrl-C midway) leaves no partial archive behind."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import pytest
from django.conf import settings
from django.core.management import call_command
from django.urls import reverse

from annotator.models import AnnotationProject
from tests.annotator.factories import import_rater_labels, make_project, make_rater

pytestmark = pytest.mark.django_db


@pytest.fixture
def rated(demo_dir) -> AnnotationProject:
    project = make_project(demo_dir, slug="sem", kind="semantic")
    import_rater_labels(project, demo_dir)
    return project


@pytest.fixture
def exports(tmp_path) -> Path:
    """Return an empty folder for the exports (tmp_path also holds the takes and media)."""
    folder = tmp_path / "exports"
    folder.mkdir()
    return folder


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _half_then_fail(exception: BaseException):
    """Return a Path.write_text that writes half the text, then raises exception."""

    def write_text(self, data, *args, **kwargs):
        with open(self, "w", encoding="utf-8") as handle:
            handle.write(data[: len(data) // 2])
        raise exception

    return write_text


def test_an_interrupted_labels_export_with_media_leaves_no_folder(rated, exports, monkeypatch):
    def interrupted(take, work):
        (work / f"{take.stem}.bvh").write_text("HIERARCHY\n")  # half a copy
        raise KeyboardInterrupt

    monkeypatch.setattr("annotator.services.label_export._copy_media", interrupted)
    with pytest.raises(KeyboardInterrupt):
        call_command("export_labels", "sem", str(exports / "out"), "--with-media")
    assert list(exports.iterdir()) == []


@pytest.mark.parametrize("where", ["labels", "zip"])
def test_an_interrupted_zip_download_leaves_no_scratch_folder(rated, client, monkeypatch, where):
    def failing_zip(base_name, *args, **kwargs):
        Path(f"{base_name}.zip").write_bytes(b"PK\x03\x04 half an archive")
        raise OSError("disk full")

    def failing_labels(*args, **kwargs):
        raise KeyboardInterrupt

    if where == "zip":
        monkeypatch.setattr("annotator.views.shutil.make_archive", failing_zip)
    else:
        monkeypatch.setattr("annotator.views.labels_export", failing_labels)
    client.force_login(make_rater("boss", staff=True))
    with pytest.raises((OSError, KeyboardInterrupt)):
        client.get(reverse("annotator:labels_download", args=["sem"]))
    assert not list(Path(settings.VAR_DIR).glob("export-*"))


def test_an_interrupted_via3_export_keeps_the_previous_file(rated, exports, monkeypatch):
    out = exports / "rater_a.json"
    call_command("export_via3", "sem", str(out), rater="rater_a", stdout=io.StringIO())
    before = out.read_bytes()
    assert json.loads(before)["metadata"]
    monkeypatch.setattr(Path, "write_text", _half_then_fail(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        call_command("export_via3", "sem", str(out), rater="rater_b", stdout=io.StringIO())
    assert out.read_bytes() == before
    assert [p.name for p in exports.iterdir()] == ["rater_a.json"]
    with pytest.raises(OSError):
        call_command("export_via3", "sem", str(exports / "new.json"), rater="rater_b")
    assert not (exports / "new.json").exists()


def test_an_interrupted_elan_export_writes_no_take_or_keeps_the_previous_files(
    rated, exports, monkeypatch
):
    from annotator.services import interchange

    out = exports / "eaf"
    call_command("export_eaf", "sem", str(out), stdout=io.StringIO())
    before = _listing(out)
    assert len(before) == rated.takes.count() == 2
    real = interchange.eaf_export
    calls = []

    def second_take_interrupted(**kwargs):
        calls.append(kwargs["take"].stem)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(**kwargs).replace(
            "</ANNOTATION_DOCUMENT>", "<!-- new -->\n</ANNOTATION_DOCUMENT>"
        )

    monkeypatch.setattr(
        "annotator.management.commands.export_eaf.eaf_export", second_take_interrupted
    )
    with pytest.raises(KeyboardInterrupt):
        call_command("export_eaf", "sem", str(out), stdout=io.StringIO())
    assert _listing(out) == before  # not one take of the new export
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        call_command("export_eaf", "sem", str(exports / "fresh"), stdout=io.StringIO())
    assert sorted(p.name for p in exports.iterdir()) == ["eaf"]
    # Uninterrupted, the new files replace the old ones in the existing folder.
    calls.clear()
    monkeypatch.setattr(
        "annotator.management.commands.export_eaf.eaf_export",
        lambda **kw: real(**kw) + "<!-- again -->\n",
    )
    call_command("export_eaf", "sem", str(out), stdout=io.StringIO())
    after = _listing(out)
    assert set(after) == set(before) and all(
        v.endswith(b"<!-- again -->\n") for v in after.values()
    )
    shutil.rmtree(out)
