"""export_labels: BEAT files that read back to the frame arrays, round trips, nothing partial."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from django.core.management import CommandError, call_command
from django.urls import reverse

from annotator.models import Take
from annotator.selectors.annotations import project_annotations
from annotator.services.label_export import GestureRow, read_gestures, write_gestures
from core_model.formats import SEM_LEVEL_LABELS, read_emo, read_sem
from core_model.labels import fusion
from tests.annotator.factories import import_rater_labels, make_project, make_rater
from tests.annotator.test_consensus_gestures import loop_gestures

pytestmark = pytest.mark.django_db

RATERS = ("rater_a", "rater_b", "rater_c")

FPS = 15.0


def _beat_rule(rows, n_frames: int, fps: float, value) -> np.ndarray:
    """BEAT's loader, as a plain loop: the first row with start <= t <= end gives frame i."""
    out = np.zeros(n_frames)
    for i in range(n_frames):
        t = i / fps
        for row in rows:
            if row.start <= t <= row.end:
                out[i] = value(row)
                break
    return out


@pytest.fixture
def rated(demo_dir):
    semantic = make_project(demo_dir, slug="sem", kind="semantic")
    emotion = make_project(demo_dir, slug="emo", kind="emotion")
    import_rater_labels(semantic, demo_dir, RATERS)
    import_rater_labels(emotion, demo_dir, RATERS)
    return semantic, emotion


def test_exported_files_read_back_by_beats_rule_give_the_frame_arrays(rated, tmp_path):
    out = tmp_path / "export"
    call_command("export_labels", "sem", "emo", str(out), stdout=io.StringIO())
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["fps"] == FPS and manifest["mode"] == "product"
    assert {p["slug"] for p in manifest["projects"]} == {"sem", "emo"}
    keywords = []
    for stem, entry in manifest["takes"].items():
        assert entry["sem_raters"] == ["rater_a", "rater_b", "rater_c"]
        sem = np.load(out / f"{stem}.sem.npy")
        emo = np.load(out / f"{stem}.emo.npy")
        assert sem.dtype == np.float32 and emo.dtype == np.int8
        assert sem.shape == emo.shape == (entry["frames"],)
        sem_rows = read_sem(out / "sem" / f"{stem}.txt")
        emo_rows = read_emo(out / "emo" / f"{stem}.csv")
        back = _beat_rule(sem_rows, entry["frames"], FPS, lambda r: r.score)
        assert np.array_equal(back.astype(np.float32), sem)
        assert np.array_equal(_beat_rule(emo_rows, entry["frames"], FPS, lambda r: r.class_id), emo)
        assert 0 < sem.max() <= 1.0
        keywords += [row.keywords for row in sem_rows if row.keywords]
    assert "small" in keywords
    for name in manifest["files"]:
        assert (out / name).is_file(), name
    assert len(manifest["content_hash"]) == 64


def test_importing_an_export_as_a_rater_and_exporting_again_gives_the_same_files(
    demo_dir, tmp_path
):
    first = make_project(demo_dir, slug="one", kind="semantic")
    import_rater_labels(first, demo_dir, ("rater_a",))
    call_command("export_labels", "one", str(tmp_path / "a"), stdout=io.StringIO())
    second = make_project(demo_dir, slug="two", kind="semantic")
    call_command("import_labels", "two", str(tmp_path / "a"), rater="fused", stdout=io.StringIO())
    call_command("export_labels", "two", str(tmp_path / "b"), stdout=io.StringIO())
    for path in sorted((tmp_path / "a").rglob("*")):
        if path.is_file() and path.name != "manifest.json":
            twin = tmp_path / "b" / path.relative_to(tmp_path / "a")
            assert twin.read_bytes() == path.read_bytes(), path.name
    assert second.takes.count() == first.takes.count()


def test_with_media_makes_a_self_contained_training_folder(rated, tmp_path):
    out = tmp_path / "train"
    call_command("export_labels", "sem", str(out), "--with-media", stdout=io.StringIO())
    for stem in json.loads((out / "manifest.json").read_text())["takes"]:
        for suffix in (".bvh", ".wav", ".TextGrid", ".json"):
            assert (out / f"{stem}{suffix}").is_file()


def test_segment_and_keyword_modes_differ_from_product(rated, tmp_path):
    scores = {}
    for mode in ("product", "segment", "keyword"):
        out = tmp_path / mode
        call_command("export_labels", "sem", str(out), "--mode", mode, stdout=io.StringIO())
        stem = sorted(json.loads((out / "manifest.json").read_text())["takes"])[0]
        scores[mode] = np.load(out / f"{stem}.sem.npy")
    # product = S·K with K = 1 where no rater names a keyword; keyword mode is K there, else 0.
    assert np.all(scores["product"] <= scores["segment"] + 1e-4)
    named = scores["keyword"] > 0
    assert named.any()
    assert np.allclose(
        scores["product"][named], (scores["segment"] * scores["keyword"])[named], atol=2e-4
    )
    assert np.array_equal(scores["product"][~named], scores["segment"][~named])


def test_an_existing_folder_is_not_overwritten(rated, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(CommandError, match="not an empty folder"):
        call_command("export_labels", "sem", str(out), stdout=io.StringIO())
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_an_interrupted_export_leaves_nothing_behind(rated, tmp_path, monkeypatch):
    calls = {"n": 0}
    real_save = np.save

    def failing_save(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return real_save(*args, **kwargs)

    monkeypatch.setattr("annotator.services.label_export.np.save", failing_save)
    with pytest.raises(OSError):
        call_command("export_labels", "sem", str(tmp_path / "out"), stdout=io.StringIO())
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]
    assert not (tmp_path / "out").exists()


def test_staff_download_a_zip_and_raters_cannot(rated, client):
    rater = make_rater("r")
    client.force_login(rater)
    url = reverse("annotator:labels_download", args=["emo"])
    assert client.get(url).status_code == 302
    client.force_login(make_rater("boss", staff=True))
    response = client.get(url)
    assert response.status_code == 200
    data = b"".join(response.streaming_content)
    with zipfile.ZipFile(io.BytesIO(data)) as bundle:
        names = bundle.namelist()
    assert "emo/manifest.json" in names
    assert any(n.startswith("emo/emo/") and n.endswith(".csv") for n in names)


def test_no_annotations_is_a_clear_error(demo_dir, tmp_path):
    make_project(demo_dir, slug="empty")
    with pytest.raises(CommandError, match="no take has submitted annotations"):
        call_command("export_labels", "empty", str(tmp_path / "x"), stdout=io.StringIO())
    assert not (tmp_path / "x").exists()
    assert Path(tmp_path).is_dir()


def test_the_gesture_list_has_one_row_per_consensus_gesture_and_reads_back(rated, tmp_path):
    out = tmp_path / "export"
    call_command("export_labels", "sem", str(out), "--fps", "30", stdout=io.StringIO())
    manifest = json.loads((out / "manifest.json").read_text())
    semantic, _ = rated
    fps = 30.0
    cut_rows = gestures = 0
    for ratings in project_annotations(semantic, fps=fps):
        stem = ratings.take.stem
        words = dict(Take.objects.get(stem=stem).words.values_list("index", "text"))
        rows = read_gestures(out / "gestures" / f"{stem}.csv")
        assert manifest["takes"][stem]["consensus_gestures"] == len(rows)
        # Expected gestures from the per-frame loop over the raters' segments, at the export's
        # fps; the loop reads the fused score and keyword the sem.npy and sem rows were made of.
        fused = fusion.fuse_semantic(ratings.segments, n_frames=ratings.n_frames, fps=fps)
        want = loop_gestures(
            ratings.segments, ratings.n_frames, fps, fused.score, fused.consensus_keyword
        )
        assert len(rows) == len(want) > 0
        sem = np.load(out / f"{stem}.sem.npy")
        for row, expected in zip(rows, want, strict=True):
            assert (row.first_frame, row.last_frame) == (expected["first"], expected["last"])
            assert row.level == expected["level"] and row.label == SEM_LEVEL_LABELS[row.level]
            assert row.raters == expected["raters"] and row.take_raters == 3
            assert row.keywords == " ".join(words[i] for i in expected["keywords"])
            assert row.mean_score == pytest.approx(expected["mean_score"], abs=5e-5 + 1e-9)
            assert row.mean_score == pytest.approx(
                float(sem[row.first_frame : row.last_frame + 1].mean()), abs=1e-4
            )
            covered = [i for i in range(ratings.n_frames) if row.start <= i / fps <= row.end]
            assert covered == list(range(row.first_frame, row.last_frame + 1))
        gestures += len(rows)
        cut_rows += sum(1 for r in read_sem(out / "sem" / f"{stem}.txt") if r.score > 0)
    # The point of the file: the BEAT rows cut gestures wherever the fused score changes.
    assert cut_rows > gestures


def test_the_manifest_describes_every_file_it_lists(rated, tmp_path):
    out = tmp_path / "export"
    call_command("export_labels", "sem", "emo", str(out), "--with-media", stdout=io.StringIO())
    manifest = json.loads((out / "manifest.json").read_text())
    descriptions = manifest["file_descriptions"]
    assert "gestures/<stem>.csv" in descriptions and "emo/<stem>.csv" in descriptions
    stems = list(manifest["takes"])

    def described(name: str) -> bool:
        for pattern in descriptions:
            for stem in stems:
                head, *suffixes = pattern.replace("<stem>", stem).split(", ")
                if name == head or any(name == f"{stem}{suffix}" for suffix in suffixes):
                    return True
        return False

    assert [name for name in manifest["files"] if not described(name)] == []
    only_sem = tmp_path / "sem-only"
    call_command("export_labels", "sem", str(only_sem), stdout=io.StringIO())
    kinds = json.loads((only_sem / "manifest.json").read_text())["file_descriptions"]
    assert set(kinds) == {"sem/<stem>.txt", "<stem>.sem.npy", "gestures/<stem>.csv"}


def test_gesture_rows_write_and_read_back_exactly(tmp_path):
    rows = [
        GestureRow(0.0, 1.033, 0, 15, 5, "05_iconic_l", 0.4567, 'big, "small"', 2, 3),
        GestureRow(1.1, 2.0, 16, 29, 10, "10_metaphoric_h", 1.0, "", 3, 3),
        # A transcript word a spreadsheet would run: quoted in the file, read back as it was.
        GestureRow(2.1, 2.5, 31, 37, 3, "03_deictic_m", 0.3, "=cmd|'/C calc'!A0 go", 2, 3),
    ]
    path = tmp_path / "g.csv"
    write_gestures(path, rows)
    assert read_gestures(path) == rows
    assert ",'=cmd|" in path.read_text()
    assert path.read_text().splitlines()[0] == (
        "start,end,first_frame,last_frame,level,label,mean_score,keywords,raters,take_raters"
    )
