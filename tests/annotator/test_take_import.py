"""import_takes: validation before writing, atomicity, idempotency, the skipped bad take."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import numpy as np
import pytest
from django.core.management import CommandError, call_command

from annotator.models import AnnotationProject, ProjectTake, Take, TakeFile, Word
from annotator.services import project_get_or_create, take_import, takes_import_dir
from annotator.take_sources import take_prepare, takes_discover
from core_model.formats import Audio, read_bvh, read_textgrid, read_wav, write_wav

pytestmark = pytest.mark.django_db


def _stems(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.bvh"))


def _run_import(folder: Path, slug: str = "demo", kind: str = "semantic") -> str:
    out = io.StringIO()
    call_command("import_takes", str(folder), project=slug, kind=kind, stdout=out)
    return out.getvalue()


def _corrupt_motion_line(bvh: Path) -> int:
    """Replace one number of the third motion line with a word; return that line's number."""
    lines = bvh.read_text().splitlines(keepends=True)
    first_motion = next(i for i, line in enumerate(lines) if line.lower().startswith("frame time"))
    target = first_motion + 3
    values = lines[target].split()
    values[5] = "oops"
    lines[target] = " ".join(values) + "\n"
    bvh.write_text("".join(lines))
    return target + 1


def test_import_creates_project_takes_files_and_words(demo_dir):
    output = _run_import(demo_dir)
    stems = _stems(demo_dir)
    project = AnnotationProject.objects.get(slug="demo")
    assert project.kind == "semantic"
    assert sorted(project.takes.values_list("stem", flat=True)) == stems
    take = Take.objects.get(stem=stems[0])
    words = read_textgrid(demo_dir / f"{stems[0]}.TextGrid")
    stored = list(take.words.values_list("text", "start", "end"))
    assert [w[0] for w in stored] == [w.text for w in words if w.start < take.duration]
    assert take.speaker_id is not None and take.speaker_name
    assert take.language == "English"
    assert take.has_beat_skeleton and take.joint_count == 75
    kinds = set(take.files.values_list("kind", flat=True))
    assert {"bvh", "wav", "textgrid", "facial", "sem", "emo"} <= kinds
    assert {"playback_motion", "playback_skeleton"} <= kinds
    assert f"[1/{len(stems)}]" in output and f"[{len(stems)}/{len(stems)}]" in output


def test_stored_files_are_the_source_bytes(demo_dir):
    _run_import(demo_dir)
    stem = _stems(demo_dir)[0]
    stored = TakeFile.objects.get(take__stem=stem, kind="bvh")
    with stored.file.open("rb") as handle:
        assert handle.read() == (demo_dir / f"{stem}.bvh").read_bytes()


def test_playback_motion_is_float32_positions_at_30fps(demo_dir):
    _run_import(demo_dir)
    take = Take.objects.first()
    playback = TakeFile.objects.get(take=take, kind="playback_motion")
    with playback.file.open("rb") as handle:
        positions = np.frombuffer(handle.read(), dtype="<f4")
    frames = int(take.duration * 30)
    assert positions.size == frames * take.joint_count * 3
    positions = positions.reshape(frames, take.joint_count, 3)
    # The hips of frame 0 sit at the first BVH frame's root position.
    motion = read_bvh(Path(TakeFile.objects.get(take=take, kind="bvh").file.path))
    assert np.allclose(positions[0, 0], motion.frames[0, :3], atol=1e-3)
    assert np.ptp(positions[:, motion.joint_index("RightHand")], axis=0).max() > 1.0


def test_second_import_imports_nothing_twice(demo_dir):
    _run_import(demo_dir)
    counts = (Take.objects.count(), TakeFile.objects.count(), Word.objects.count())
    output = _run_import(demo_dir)
    assert (Take.objects.count(), TakeFile.objects.count(), Word.objects.count()) == counts
    assert output.count("already imported") == len(_stems(demo_dir))
    assert ProjectTake.objects.count() == len(_stems(demo_dir))


def test_import_into_a_second_project_links_existing_takes(demo_dir):
    _run_import(demo_dir, slug="sem")
    output = _run_import(demo_dir, slug="emo", kind="emotion")
    assert Take.objects.count() == len(_stems(demo_dir))
    assert AnnotationProject.objects.get(slug="emo").takes.count() == len(_stems(demo_dir))
    assert "added to emo" in output


def test_malformed_take_is_reported_with_file_and_line_and_skipped(demo_dir):
    bad, good = _stems(demo_dir)[:2]
    line = _corrupt_motion_line(demo_dir / f"{bad}.bvh")
    out = io.StringIO()
    with pytest.raises(CommandError, match="1 take"):
        call_command("import_takes", str(demo_dir), project="p", kind="semantic", stdout=out)
    output = out.getvalue()
    assert f"{bad}: failed" in output
    assert f"{bad}.bvh:{line}:" in output
    assert list(Take.objects.values_list("stem", flat=True)) == [good]
    assert not TakeFile.objects.filter(take__stem=bad).exists()


def test_missing_required_file_names_what_is_missing(demo_dir):
    stem = _stems(demo_dir)[0]
    (demo_dir / f"{stem}.TextGrid").unlink()
    outcomes = takes_import_dir(root=demo_dir, project=None)
    failed = {o.stem: o.message for o in outcomes if o.failed}
    assert "missing .textgrid" in failed[stem]


def test_changed_files_under_an_imported_stem_are_refused(demo_dir):
    _run_import(demo_dir)
    stem = _stems(demo_dir)[0]
    with open(demo_dir / f"{stem}.TextGrid", "a") as handle:
        handle.write("\n")
    outcomes = {o.stem: o for o in takes_import_dir(root=demo_dir, project=None)}
    assert outcomes[stem].failed
    assert outcomes[stem].message == (
        "a different take with this stem is already imported (in demo): its files differ from "
        f"these; give the new take's files another stem (e.g. {stem}_v2.bvh, .wav, .TextGrid, …) "
        "or delete the old take in the admin first"
    )


def test_a_log_gets_one_line_per_take_and_no_carriage_returns(demo_dir):
    output = _run_import(demo_dir)
    assert "\r" not in output
    take_lines = [line for line in output.splitlines() if line.startswith("[")]
    assert [line.split("]")[0] for line in take_lines] == [
        f"[{n}/{len(_stems(demo_dir))}" for n in range(1, len(_stems(demo_dir)) + 1)
    ]


def test_a_project_made_on_import_gets_a_readable_name():
    project, created = project_get_or_create(slug="beat-semantic_v2", kind="semantic")
    assert created and project.name == "Beat semantic v2"
    named, _ = project_get_or_create(slug="other", kind="semantic", name="My own name")
    assert named.name == "My own name"


def test_failure_during_the_write_leaves_no_rows_and_no_files(demo_dir, monkeypatch, settings):
    project, _ = project_get_or_create(slug="atomic", kind="semantic")
    source = takes_discover(demo_dir)[0]
    prepared = take_prepare(source)

    def explode(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Word.objects, "bulk_create", explode)
    with pytest.raises(RuntimeError):
        take_import(prepared=prepared, project=project)
    assert not Take.objects.exists() and not TakeFile.objects.exists()
    media = Path(settings.MEDIA_ROOT) / "takes" / source.stem
    assert not media.exists() or not any(media.iterdir())


def test_files_a_killed_import_left_are_replaced_not_kept_beside_suffixed_copies(
    demo_dir, settings, caplog
):
    # What a worker SIGKILLed while storing the take leaves: some of its files, no rows.
    source = takes_discover(demo_dir)[0]
    folder = Path(settings.MEDIA_ROOT) / "takes" / source.stem
    folder.mkdir(parents=True)
    bvh = source.files["bvh"]
    (folder / bvh.name).write_bytes(b"half a file")
    (folder / f"{source.stem}.playback.f32").write_bytes(b"stale")
    outcome = take_import(prepared=take_prepare(source), project=None)
    assert outcome.status == "imported"
    take = Take.objects.get(stem=source.stem)
    stored = dict(take.files.values_list("kind", "file"))
    # The plain names (no random suffix), and every file in the folder is one of the take's.
    assert stored["bvh"] == f"takes/{source.stem}/{bvh.name}"
    assert (folder / bvh.name).read_bytes() == bvh.read_bytes()
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        Path(name).name for name in stored.values()
    )
    assert "removed 2 files an interrupted import left" in caplog.text


def test_modalities_differing_by_more_than_a_second_warn_and_use_the_shortest(demo_dir):
    stem = _stems(demo_dir)[0]
    wav = demo_dir / f"{stem}.wav"
    audio = read_wav(wav)
    cut = audio.samples[: len(audio.samples) - 2 * audio.sample_rate]
    write_wav(Audio(samples=cut, sample_rate=audio.sample_rate), wav)
    outcomes = {o.stem: o for o in takes_import_dir(root=demo_dir, project=None)}
    assert any("differ by more than 1 s" in w for w in outcomes[stem].warnings)
    take = Take.objects.get(stem=stem)
    assert take.duration == pytest.approx(len(cut) / audio.sample_rate, abs=1e-3)
    assert take.warnings


def test_non_beat_stem_and_skeleton_import_with_fields_left_empty(demo_dir, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    stem = _stems(demo_dir)[0]
    for suffix in (".wav", ".TextGrid"):
        shutil.copy(demo_dir / f"{stem}{suffix}", other / f"interview-07{suffix}")
    frames = 120 * 7
    lines = [
        "HIERARCHY",
        "ROOT pelvis",
        "{",
        "  OFFSET 0 0 0",
        "  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation",
        "  JOINT chest",
        "  {",
        "    OFFSET 0 20 0",
        "    CHANNELS 3 Xrotation Yrotation Zrotation",
        "    End Site",
        "    {",
        "      OFFSET 0 10 0",
        "    }",
        "  }",
        "}",
        "MOTION",
        f"Frames: {frames}",
        "Frame Time: 0.00833333",
    ]
    lines += [" ".join(["0"] * 9)] * frames
    (other / "interview-07.bvh").write_text("\n".join(lines) + "\n")
    outcomes = takes_import_dir(root=other, project=None)
    assert [o.status for o in outcomes] == ["imported"]
    take = Take.objects.get(stem="interview-07")
    assert take.speaker_id is None and take.recording_type is None and take.language == ""
    assert take.joint_count == 2 and not take.has_beat_skeleton


def test_takes_in_per_speaker_folders_are_found_with_labels_above(demo_dir, tmp_path):
    nested = tmp_path / "beat"
    stem = _stems(demo_dir)[0]
    speaker = nested / stem.split("_")[0]
    speaker.mkdir(parents=True)
    for path in demo_dir.glob(f"{stem}.*"):
        shutil.copy(path, speaker / path.name)
    (nested / "sem").mkdir()
    shutil.copy(demo_dir / "sem" / f"{stem}.txt", nested / "sem" / f"{stem}.txt")
    sources = takes_discover(nested)
    assert [s.stem for s in sources] == [stem]
    assert sources[0].files["sem"] == nested / "sem" / f"{stem}.txt"
    assert "emo" not in sources[0].files


def test_project_kind_mismatch_is_a_clear_command_error(demo_dir):
    _run_import(demo_dir, slug="p", kind="semantic")
    with pytest.raises(CommandError, match="is a semantic project, not emotion"):
        _run_import(demo_dir, slug="p", kind="emotion")


def test_missing_directory_is_a_clear_command_error(tmp_path):
    with pytest.raises(CommandError, match="not a folder"):
        _run_import(tmp_path / "nope")


def test_the_same_take_without_its_label_files_is_the_same_take(demo_dir, tmp_path):
    _run_import(demo_dir)
    bare = tmp_path / "bare"
    bare.mkdir()
    stem = _stems(demo_dir)[0]
    for path in demo_dir.glob(f"{stem}.*"):
        shutil.copy(path, bare / path.name)
    outcomes = takes_import_dir(root=bare, project=None)
    assert [(o.stem, o.status) for o in outcomes] == [(stem, "unchanged")]


def test_a_take_shorter_than_one_label_frame_is_refused_by_name(demo_dir):
    stem = _stems(demo_dir)[0]
    bvh = demo_dir / f"{stem}.bvh"
    lines = bvh.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.lower().startswith("frames:"))
    # Two frames 1 ms apart: a valid rate, but the take lasts less than one 15 fps label frame.
    lines[at : at + 2] = ["Frames: 2", "Frame Time: 0.001"]
    bvh.write_text("\n".join(lines[: at + 4]) + "\n")
    outcomes = takes_import_dir(root=demo_dir, project=None)
    failed = {o.stem: o.message for o in outcomes if o.failed}
    assert "shorter than one label frame (1/15 s)" in failed[stem]
    assert "motion 0.002 s" in failed[stem]
    assert not Take.objects.filter(stem=stem).exists()
