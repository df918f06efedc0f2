"""Database writes of the annotator app: every write goes through one function here."""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import secrets
import shutil
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path

from django.contrib.auth import get_user_model
from django.core.exceptions import ValidationError
from django.core.files import File
from django.core.files.base import ContentFile
from django.db import IntegrityError, transaction
from django.utils import timezone

from annotator.models import (
    AnnotationProject,
    ImportJob,
    ProjectTake,
    Take,
    TakeFile,
    Word,
    take_upload_path,
)
from annotator.take_sources import (
    MEDIA_KINDS,
    PreparedTake,
    TakeError,
    TakeSource,
    take_prepare,
    take_source_hashes,
    takes_discover,
)
from common.worker_recovery import (
    STALE_AFTER,
    execution_claim,
    execution_running,
    executions_recover,
)

logger = logging.getLogger(__name__)

ProgressCallback = Callable[[int, int, "ImportOutcome | None", str], None]

IMPORT_TASK_PATH = "annotator.tasks.import_job_run"
# An import job whose worker stopped is resumed at most this many times.
MAX_IMPORT_RESUMES = 2


@dataclass
class ImportOutcome:
    stem: str
    status: str  # imported | unchanged | added | failed
    message: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def failed(self) -> bool:
        return self.status == "failed"

    def as_line(self) -> str:
        """Return the one-line summary printed per take."""
        line = f"{self.stem}: {self.status}"
        if self.message:
            line += f" — {self.message}"
        for warning in self.warnings:
            line += f"\n    warning: {warning}"
        return line


def _name_from_slug(slug: str) -> str:
    """Return a readable project name for a slug: "beat-semantic_v2" → "Beat semantic v2"."""
    words = slug.replace("_", " ").replace("-", " ").split()
    return " ".join(words).capitalize() if words else slug


def project_get_or_create(
    *, slug: str, kind: str, name: str = "", raters_per_take: int | None = None
) -> tuple[AnnotationProject, bool]:
    """Return the project with this slug (created when missing) and whether it was created."""
    if kind not in AnnotationProject.Kind.values:
        raise ValidationError(f"unknown project kind {kind!r} (semantic or emotion)")
    with transaction.atomic():
        project = AnnotationProject.objects.select_for_update().filter(slug=slug).first()
        if project is not None:
            if project.kind != kind:
                raise ValidationError(
                    f"project {slug!r} exists and is a {project.kind} project, not {kind}"
                )
            return project, False
        project = AnnotationProject(slug=slug, kind=kind, name=name or _name_from_slug(slug))
        if raters_per_take is not None:
            project.raters_per_take = raters_per_take
        project.full_clean()
        project.save()
        return project, True


def take_import(*, prepared: PreparedTake, project: AnnotationProject | None) -> ImportOutcome:
    """Return the outcome of writing one validated take (and its project link) atomically."""
    stored: list[TakeFile] = []
    try:
        with transaction.atomic():
            take = Take.objects.create(
                stem=prepared.source.stem,
                speaker_id=prepared.name.speaker_id,
                speaker_name=prepared.name.speaker_name,
                recording_type=prepared.name.recording_type,
                language=prepared.name.language,
                is_conversation=prepared.name.is_conversation,
                duration=prepared.duration,
                fps=prepared.fps,
                frame_count=prepared.frame_count,
                joint_count=prepared.joint_count,
                has_beat_skeleton=prepared.has_beat_skeleton,
                audio_sample_rate=prepared.audio_sample_rate,
                content_hash=prepared.content_hash,
                warnings=prepared.warnings,
            )
            _take_folder_clear(take)
            for kind, path in sorted(prepared.source.files.items()):
                with open(path, "rb") as handle:
                    stored.append(
                        _take_file_store(
                            take=take,
                            kind=kind,
                            name=path.name,
                            content=File(handle),
                            sha256=prepared.file_hashes[kind],
                        )
                    )
            derived = (
                (TakeFile.Kind.PLAYBACK_MOTION, "playback.f32", prepared.playback_motion),
                (TakeFile.Kind.PLAYBACK_SKELETON, "skeleton.json", prepared.playback_skeleton),
                (TakeFile.Kind.PEAKS, "peaks.json", prepared.peaks),
            )
            for kind, suffix, data in derived:
                stored.append(
                    _take_file_store(
                        take=take,
                        kind=kind,
                        name=f"{take.stem}.{suffix}",
                        content=ContentFile(data),
                    )
                )
            Word.objects.bulk_create(
                Word(take=take, index=i, start=w.start, end=w.end, text=w.text)
                for i, w in enumerate(prepared.words)
            )
            if project is not None:
                ProjectTake.objects.create(project=project, take=take)
    except BaseException:
        # Storage is not transactional: remove what this attempt wrote.
        for take_file in stored:
            take_file.file.storage.delete(take_file.file.name)
        raise
    return ImportOutcome(
        stem=take.stem,
        status="imported",
        message=f"{take.duration:.1f} s, {len(prepared.words)} words, {take.joint_count} joints",
        warnings=list(prepared.warnings),
    )


def _take_folder_clear(take: Take) -> None:
    """Remove the leftover files from a new take's storage folder (logged as a warning)."""
    # A worker killed while storing a take leaves its files behind (storage is not
    # transactional; its rows were rolled back). The stem is ours now that this transaction
    # holds the new Take row, so whatever is in the folder belongs to no stored take; left
    # there, the files would make every name of this import get a random suffix.
    storage = TakeFile._meta.get_field("file").storage
    folder = take_upload_path(TakeFile(take=take), "").rstrip("/")
    if not storage.exists(folder):
        return
    _, names = storage.listdir(folder)
    referenced = set(
        TakeFile.objects.filter(file__startswith=f"{folder}/").values_list("file", flat=True)
    )
    removed = []
    for name in names:
        path = f"{folder}/{name}"
        if path not in referenced:
            storage.delete(path)
            removed.append(name)
    if removed:
        logger.warning(
            "take %s: removed %d files an interrupted import left", take.stem, len(removed)
        )


def _take_file_store(
    *, take: Take, kind: str, name: str, content: File, sha256: str | None = None
) -> TakeFile:
    if sha256 is None:
        sha256 = hashlib.sha256(content.read()).hexdigest()
        content.seek(0)
    take_file = TakeFile(take=take, kind=kind, size=content.size, sha256=sha256)
    take_file.file.save(name, content, save=False)
    take_file.save()
    return take_file


def take_source_import(*, source: TakeSource, project: AnnotationProject | None) -> ImportOutcome:
    """Return the outcome of importing one discovered take; a bad take fails alone."""
    try:
        if source.problems:
            raise TakeError("; ".join(source.problems))
        hashes = take_source_hashes(source)
        existing = Take.objects.filter(stem=source.stem).first()
        if existing is not None:
            return _existing_take_link(existing=existing, file_hashes=hashes[1], project=project)
        prepared = take_prepare(source, hashes=hashes)
        return take_import(prepared=prepared, project=project)
    except TakeError as error:
        return ImportOutcome(stem=source.stem, status="failed", message=str(error))
    except IntegrityError:
        # Another import created this stem between our check and our write.
        return ImportOutcome(
            stem=source.stem, status="failed", message="imported concurrently by another job; retry"
        )


def _existing_take_link(
    *, existing: Take, file_hashes: dict[str, str], project: AnnotationProject | None
) -> ImportOutcome:
    # Compared file by file with what is stored, so only the media decide (labels beside a
    # take may come and go) and the answer does not depend on how the take hash is formed.
    stored = dict(existing.files.filter(kind__in=MEDIA_KINDS).values_list("kind", "sha256"))
    offered = {kind: digest for kind, digest in file_hashes.items() if kind in MEDIA_KINDS}
    if stored != offered:
        holders = sorted(existing.projects.values_list("slug", flat=True))
        where = f" (in {', '.join(holders)})" if holders else " (in no project)"
        return ImportOutcome(
            stem=existing.stem,
            status="failed",
            message=f"a different take with this stem is already imported{where}: its files "
            "differ from these; give the new take's files another stem (e.g. "
            f"{existing.stem}_v2.bvh, .wav, .TextGrid, …) or delete the old take in the admin "
            "first",
        )
    if project is None or ProjectTake.objects.filter(project=project, take=existing).exists():
        return ImportOutcome(stem=existing.stem, status="unchanged", message="already imported")
    ProjectTake.objects.get_or_create(project=project, take=existing)
    return ImportOutcome(
        stem=existing.stem, status="added", message=f"already imported; added to {project.slug}"
    )


def takes_import_dir(
    *,
    root: Path,
    project: AnnotationProject | None,
    on_progress: ProgressCallback | None = None,
    skip: Collection[str] = (),
    paths_relative: bool = False,
) -> list[ImportOutcome]:
    """Return one outcome per take found under root (but the stems in skip), each imported
    atomically; with paths_relative, messages name files relative to root (an upload's folder
    is the server's business: the person who uploaded knows the paths inside their archive)."""
    sources = takes_discover(Path(root))
    outcomes = []
    for number, source in enumerate(sources, start=1):
        if source.stem in skip:
            continue
        if on_progress is not None:
            on_progress(number, len(sources), None, source.stem)
        outcome = take_source_import(source=source, project=project)
        if paths_relative:
            outcome = _paths_relative(outcome, Path(root))
        outcomes.append(outcome)
        if on_progress is not None:
            on_progress(number, len(sources), outcome, source.stem)
    return outcomes


def _paths_relative(outcome: ImportOutcome, root: Path) -> ImportOutcome:
    prefixes = {f"{root}{os.sep}", f"{root.resolve()}{os.sep}"}

    def relative(text: str) -> str:
        for prefix in prefixes:
            text = text.replace(prefix, "")
        return text

    return dataclasses.replace(
        outcome,
        message=relative(outcome.message),
        warnings=[relative(warning) for warning in outcome.warnings],
    )


def import_job_create(*, project: AnnotationProject, user, upload_dir: Path) -> ImportJob:
    """Return a queued import job for an uploaded folder, enqueued once the row is committed."""
    from annotator.tasks import import_job_run

    with transaction.atomic():
        job = ImportJob.objects.create(project=project, created_by=user, upload_dir=str(upload_dir))
        transaction.on_commit(lambda: import_job_run.enqueue(job_id=job.pk))
    return job


def import_job_execute(*, job_id: int) -> ImportJob:
    """Return the job after importing its upload, recording progress as it goes.

    A job that is not queued (finished, or taken by another execution) is returned untouched.
    A resumed job skips the takes its report already holds; a take the stopped worker had
    imported without reporting it is found already imported (each take is atomic).
    """
    claimed = execution_claim(
        ImportJob.objects.select_related("project"), job_id, changes=_import_resume_noted
    )
    if claimed is None:
        logger.warning("import job %s is not queued; not executing it again", job_id)
        return ImportJob.objects.get(pk=job_id)
    job, attempt = claimed
    report = list(job.report)
    reported = {row["stem"] for row in report}
    with execution_running(job, attempt) as current:

        def record(number: int, total: int, outcome: ImportOutcome | None, stem: str) -> None:
            if outcome is None:
                current.update(total=total, done=number - 1, heartbeat_at=timezone.now())
                return
            report.append(
                {
                    "stem": outcome.stem,
                    "status": outcome.status,
                    "message": outcome.message,
                    "warnings": outcome.warnings,
                }
            )
            current.update(total=total, done=number, report=report, heartbeat_at=timezone.now())

        try:
            takes_import_dir(
                root=Path(job.upload_dir),
                project=job.project,
                on_progress=record,
                skip=reported,
                paths_relative=True,
            )
        except Exception as error:  # the job records any failure for the page to show
            logger.exception("import job %s failed", job.pk)
            finished = current.filter(status=ImportJob.Status.RUNNING).update(
                status=ImportJob.Status.FAILED, error=str(error), finished_at=timezone.now()
            )
        else:
            finished = current.filter(status=ImportJob.Status.RUNNING).update(
                status=ImportJob.Status.DONE, finished_at=timezone.now()
            )
    if finished:  # a job requeued meanwhile still needs its upload
        _upload_remove(job)
    job.refresh_from_db()
    return job


def _import_resume_noted(job: ImportJob) -> dict:
    """Return the interruptions with the resumption of the last stop noted."""
    if not job.interruptions:
        return {}
    last = {**job.interruptions[-1], "resumed_at": timezone.now().isoformat()}
    return {"interruptions": [*job.interruptions[:-1], last]}


def _upload_remove(job: ImportJob) -> None:
    shutil.rmtree(job.upload_dir, ignore_errors=True)


def import_jobs_recover(*, stale_after: timedelta = STALE_AFTER) -> list[ImportJob]:
    """Return the running import jobs whose worker stopped, each queued to resume or failed.

    A worker has stopped when its process is gone from this host or its heartbeat is older
    than stale_after. The job is resumed (the takes already imported are skipped or found
    already imported) up to MAX_IMPORT_RESUMES times, then fails with the reason and its
    upload is removed.
    """
    from annotator.tasks import import_job_run

    return executions_recover(
        rows=ImportJob.objects.all(),
        task_path=IMPORT_TASK_PATH,
        id_kwarg="job_id",
        activity="the import",
        noun="import job",
        max_resumes=MAX_IMPORT_RESUMES,
        requeue=lambda pk: import_job_run.enqueue(job_id=pk),
        details=lambda job: {"done": job.done, "total": job.total},
        on_fail=_upload_remove,
        stale_after=stale_after,
    )


def user_create_with_password(
    *, username: str, is_staff: bool = False, password: str | None = None
) -> tuple[object, str]:
    """Return a user with this username and its password (generated), replacing any old password."""
    user_model = get_user_model()
    password = password or secrets.token_urlsafe(12)
    with transaction.atomic():
        user, _ = user_model.objects.get_or_create(username=username)
        user.is_staff = is_staff
        user.set_password(password)
        user.save()
    return user, password


def project_annotators_add(*, project: AnnotationProject, users) -> None:
    """Allow these users to annotate the project."""
    project.annotators.add(*users)
