"""Exporting fused labels for training (docs/design/annotation.md#export): BEAT sem/emo files, frame arrays, manifest."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import uuid
from dataclasses import astuple, dataclass, fields
from pathlib import Path
from typing import cast

import numpy as np
from django.utils import timezone

from annotator.models import AnnotationProject, Take, TakeFile
from annotator.selectors.agreement import project_agreement_report
from annotator.selectors.annotations import project_annotations
from annotator.take_sources import file_sha256
from common.errors import DomainError
from common.spreadsheet import csv_writer, spreadsheet_text
from core_model.formats import (
    BEAT_LABEL_FPS,
    SEM_LEVEL_LABELS,
    EmoRow,
    SemRow,
    write_emo,
    write_sem,
)
from core_model.labels import fusion

MANIFEST_FORMAT = "gesturelab-labels/1"
# Scores are written with 4 decimals; the .npy holds exactly the written values (as float32).
SCORE_DECIMALS = 4
MEDIA_KINDS = (TakeFile.Kind.BVH, TakeFile.Kind.WAV, TakeFile.Kind.TEXTGRID, TakeFile.Kind.FACIAL)


GESTURE_FOLDER = "gestures"
# What each exported file is, by name pattern: written into the manifest so that the folder
# explains itself to whoever trains on it or counts from it.
FILE_DESCRIPTIONS = {
    "sem/<stem>.txt": (
        "BEAT semantic rows of the fused labels (tab-separated: label, start, end, duration, "
        "score, keyword). A row ends wherever the fused score, consensus level or consensus "
        "keyword changes, so one gesture is often several rows: count gestures from "
        "gestures/<stem>.csv, not from these rows. Read with BEAT's rule at the manifest's fps "
        "they give <stem>.sem.npy exactly."
    ),
    "<stem>.sem.npy": "The fused semantic score per frame at the manifest's fps (float32, 0–1).",
    "gestures/<stem>.csv": (
        "One row per consensus gesture: a maximal run of frames on which more than half of the "
        "take's raters stay inside one and the same gesture segment (level ≥ 1). Columns: start "
        "and end (s, BEAT row times: BEAT's rule at fps gives exactly first_frame..last_frame), "
        "first_frame, last_frame, level (the level with the most rater-frames, ties to the "
        "higher) and label, mean_score (mean fused score over its frames), keywords (the "
        "consensus keywords on its frames, in transcript order, space-separated), raters (how "
        "many raters have a gesture segment on at least one of its frames) of take_raters."
    ),
    "emo/<stem>.csv": (
        "BEAT emotion rows of the fused labels (name, start, end, duration, class id), one row "
        "per run of equal fused class; read with BEAT's rule they give <stem>.emo.npy exactly."
    ),
    "<stem>.emo.npy": "The fused emotion class per frame at the manifest's fps (int8, 0–7).",
    "<stem>.bvh, .wav, .TextGrid, .json": (
        "The take's motion, audio, transcript and facial files as imported (with_media only)."
    ),
}


class ExportError(DomainError):
    """An export that cannot be written; nothing was left at the destination."""

    status = 400

    def __init__(self, message: str = "") -> None:
        super().__init__("export", message)


@dataclass(frozen=True)
class GestureRow:
    """One consensus gesture of a take, as a row of gestures/<stem>.csv."""

    start: float
    end: float
    first_frame: int
    last_frame: int
    level: int
    label: str
    mean_score: float
    keywords: str
    raters: int
    take_raters: int


GESTURE_COLUMNS = tuple(field.name for field in fields(GestureRow))


def write_gestures(path: Path, rows: list[GestureRow]) -> None:
    """Write consensus gesture rows as CSV with a header (times in ms, scores with 4 decimals)."""
    with open(path, "w", encoding="utf-8", newline="") as handle:
        writer = csv_writer(handle, lineterminator="\n")
        writer.writerow(GESTURE_COLUMNS)
        for row in rows:
            values = astuple(row)
            writer.writerow(
                [f"{row.start:.3f}", f"{row.end:.3f}", *values[2:6], f"{row.mean_score:.4f}"]
                + list(values[7:])
            )


def read_gestures(path: Path) -> list[GestureRow]:
    """Return the rows of a gestures/<stem>.csv file, in file order."""
    with open(path, encoding="utf-8", newline="") as handle:
        reader = csv.DictReader(handle)
        if tuple(reader.fieldnames or ()) != GESTURE_COLUMNS:
            raise ValueError(f"{path}: columns {reader.fieldnames}, expected {GESTURE_COLUMNS}")
        return [
            GestureRow(
                start=float(line["start"]),
                end=float(line["end"]),
                first_frame=int(line["first_frame"]),
                last_frame=int(line["last_frame"]),
                level=int(line["level"]),
                label=spreadsheet_text(line["label"]),
                mean_score=float(line["mean_score"]),
                keywords=spreadsheet_text(line["keywords"]),
                raters=int(line["raters"]),
                take_raters=int(line["take_raters"]),
            )
            for line in reader
        ]


def _semantic_files(ratings, work: Path, *, fps: float, mode: fusion.FusionMode) -> dict:
    take: Take = ratings.take
    fused = fusion.fuse_semantic(ratings.segments, n_frames=ratings.n_frames, fps=fps, mode=mode)
    runs = fused.runs("score", "consensus_level", "consensus_keyword")
    score, level, keyword = runs.values
    rounded = np.round(score.astype(np.float64), SCORE_DECIMALS)
    words = dict(take.words.values_list("index", "text"))
    rows = [
        SemRow(
            label=SEM_LEVEL_LABELS[int(level[k])],
            start=float(runs.start[k]),
            end=float(runs.end[k]),
            score=float(rounded[k]),
            keywords=words.get(int(keyword[k]), "") if keyword[k] >= 0 else "",
        )
        for k in range(len(runs))
        # Frames no rater covers are left without a row: BEAT's reader gives them 0.
        if level[k] >= 0
    ]
    (work / "sem").mkdir(exist_ok=True)
    write_sem(work / "sem" / f"{take.stem}.txt", rows)
    frames = np.zeros(ratings.n_frames, dtype=np.float32)
    for k in range(len(runs)):
        if level[k] >= 0:
            frames[runs.first_frame[k] : runs.last_frame[k] + 1] = rounded[k]
    np.save(work / f"{take.stem}.sem.npy", frames)
    gestures = fusion.consensus_gestures(ratings.segments, fused)
    gesture_rows = [
        GestureRow(
            start=float(gestures.start[k]),
            end=float(gestures.end[k]),
            first_frame=int(gestures.first_frame[k]),
            last_frame=int(gestures.last_frame[k]),
            level=int(gestures.level[k]),
            label=SEM_LEVEL_LABELS[int(gestures.level[k])],
            mean_score=float(np.round(gestures.mean_score[k], SCORE_DECIMALS)),
            keywords=" ".join(words.get(int(i), "") for i in gestures.keywords(k)).strip(),
            raters=int(gestures.raters[k]),
            take_raters=gestures.n_raters,
        )
        for k in range(len(gestures))
    ]
    (work / GESTURE_FOLDER).mkdir(exist_ok=True)
    write_gestures(work / GESTURE_FOLDER / f"{take.stem}.csv", gesture_rows)
    return {
        "sem_raters": ratings.raters,
        "sem_rows": len(rows),
        "consensus_gestures": len(gesture_rows),
    }


def _emotion_files(ratings, work: Path, *, fps: float) -> dict:
    take: Take = ratings.take
    fused = fusion.fuse_emotion(ratings.segments, n_frames=ratings.n_frames, fps=fps)
    runs = fused.runs("label")
    (label,) = runs.values
    rows = [
        EmoRow(start=float(runs.start[k]), end=float(runs.end[k]), class_id=int(label[k]))
        for k in range(len(runs))
    ]
    (work / "emo").mkdir(exist_ok=True)
    write_emo(work / "emo" / f"{take.stem}.csv", rows)
    np.save(work / f"{take.stem}.emo.npy", np.asarray(fused.label, dtype=np.int8))
    return {
        "emo_raters": ratings.raters,
        "emo_rows": len(rows),
        "emotion_tie_frames": int(fused.tie_frames),
        "emotion_uncovered_frames": int(fused.uncovered_frames),
    }


def _copy_media(take: Take, work: Path) -> None:
    for stored in take.files.filter(kind__in=MEDIA_KINDS):
        with (
            stored.file.open("rb") as source,
            open(work / Path(stored.file.name).name, "wb") as sink,
        ):
            shutil.copyfileobj(source, sink, 1 << 20)


def _project_entry(project: AnnotationProject, *, fps: float) -> dict:
    """Return a project's manifest entry: its pooled agreement and what each number is."""
    report = project_agreement_report(project, fps=fps, resamples=0)
    return {
        "slug": project.slug,
        "kind": project.kind,
        "agreement": report["pooled"],
        "agreement_measures": {
            key: {"name": report["measures"][key]["name"], "n": report["measures"][key]["n"]}
            for key in report["pooled"]
        },
    }


def _file_descriptions(kinds: list[str], *, with_media: bool) -> dict[str, str]:
    """Return the descriptions of the kinds of file this export holds, by name pattern."""
    wanted = []
    if AnnotationProject.Kind.SEMANTIC in kinds:
        wanted += ["sem/<stem>.txt", "<stem>.sem.npy", f"{GESTURE_FOLDER}/<stem>.csv"]
    if AnnotationProject.Kind.EMOTION in kinds:
        wanted += ["emo/<stem>.csv", "<stem>.emo.npy"]
    if with_media:
        wanted.append("<stem>.bvh, .wav, .TextGrid, .json")
    return {pattern: FILE_DESCRIPTIONS[pattern] for pattern in wanted}


def labels_export(
    *,
    projects: list[AnnotationProject],
    out_dir: Path,
    fps: float = BEAT_LABEL_FPS,
    mode: str = "product",
    with_media: bool = False,
) -> dict:
    """Return the manifest of the fused labels written to out_dir (all of it, or nothing).

    At most one semantic and one emotion project; their takes are exported side by side.
    """
    kinds = [p.kind for p in projects]
    if not projects or len(set(kinds)) != len(kinds):
        raise ExportError("export one semantic and/or one emotion project")
    if mode not in fusion.FUSION_MODES:
        raise ExportError(f"mode must be one of {', '.join(fusion.FUSION_MODES)}")
    if not 0 < fps <= 500:
        raise ExportError("fps must be in (0, 500]")
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise ExportError(f"{out_dir} exists and is not an empty folder; nothing was written")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    # Written beside the destination and renamed at the end, so an interrupted export
    # never leaves a partial folder where a training run would look.
    work = out_dir.parent / f".{out_dir.name}.partial-{uuid.uuid4().hex[:8]}"
    work.mkdir()
    try:
        takes: dict[str, dict] = {}
        for project in projects:
            for ratings in project_annotations(project, fps=fps):
                if not ratings.raters:
                    continue
                entry = takes.setdefault(
                    ratings.take.stem,
                    {"frames": ratings.n_frames, "duration": ratings.take.duration},
                )
                if project.kind == AnnotationProject.Kind.SEMANTIC:
                    entry.update(
                        _semantic_files(ratings, work, fps=fps, mode=cast(fusion.FusionMode, mode))
                    )
                else:
                    entry.update(_emotion_files(ratings, work, fps=fps))
                if with_media and "media" not in entry:
                    _copy_media(ratings.take, work)
                    entry["media"] = True
        if not takes:
            raise ExportError("no take has submitted annotations yet; nothing was written")
        files = sorted(p for p in work.rglob("*") if p.is_file())
        hashes = {str(p.relative_to(work)): file_sha256(p) for p in files}
        combined = hashlib.sha256(
            "".join(f"{name}:{digest}\n" for name, digest in hashes.items()).encode()
        ).hexdigest()
        manifest = {
            "format": MANIFEST_FORMAT,
            "created_at": timezone.now().isoformat(),
            "fps": fps,
            "mode": mode,
            "projects": [_project_entry(project, fps=fps) for project in projects],
            "takes": takes,
            "file_descriptions": _file_descriptions(kinds, with_media=with_media),
            "files": hashes,
            "content_hash": combined,
        }
        (work / "manifest.json").write_text(json.dumps(manifest, indent=2))
        if out_dir.exists():
            out_dir.rmdir()
        os.replace(work, out_dir)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return manifest
