"""Database writes of study set-up: studies, questions, stimuli (with their metrics), status."""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import numpy as np
from django.core.exceptions import ValidationError
from django.core.files.base import ContentFile, File
from django.db import IntegrityError, transaction
from django.db.models.fields.files import FieldFile
from django.utils import timezone

from annotator.models import AnnotationProject, Take, TakeFile
from annotator.selectors import project_annotations
from common.worker_recovery import (
    STALE_AFTER,
    execution_claim,
    execution_running,
    executions_recover,
)
from core_model import clips
from core_model.formats import (
    BEAT_LABEL_FPS,
    Audio,
    BvhMotion,
    FormatError,
    read_bvh,
    read_wav,
    write_bvh,
    write_wav,
)
from core_model.labels import fusion
from core_model.playback import playback_data
from runs.models import ModelRun
from runs.services import model_run_generate_take, model_run_take_check
from studies.models import Question, Stimulus, StimulusGeneration, Study

logger = logging.getLogger(__name__)
VIDEO_SUFFIXES = (".mp4", ".webm", ".mov", ".m4v")
# An uploaded clip may be this much longer or shorter than its window (the metrics' tolerance).
UPLOAD_LENGTH_TOLERANCE_S = 1.0


# ---------------------------------------------------------------- studies and questions


def study_create(
    *,
    slug: str,
    title: str,
    instructions: str = "",
    consent_text: str = "",
    clips_per_participant: int = 15,
    attention_checks: int = 2,
    max_attention_failures: int = 2,
    max_fast_plays: int | None = None,
    redirect_url: str = "",
    screened_out_code: str = "",
    completion_code: str | None = None,
    lease_minutes: int = 120,
    label_project: AnnotationProject | None = None,
    created_by=None,
) -> Study:
    """Return a new draft study; ValidationError if a field is invalid or the slug is taken."""
    if label_project is not None and label_project.kind != AnnotationProject.Kind.SEMANTIC:
        raise ValidationError("the label project must be a semantic project (its fused labels)")
    study = Study(
        slug=slug,
        title=title,
        instructions=instructions,
        consent_text=consent_text,
        clips_per_participant=clips_per_participant,
        attention_checks=attention_checks,
        max_attention_failures=max_attention_failures,
        max_fast_plays=max_fast_plays,
        redirect_url=redirect_url,
        screened_out_code=screened_out_code,
        lease_minutes=lease_minutes,
        label_project=label_project,
        created_by=created_by,
    )
    if completion_code:
        study.completion_code = completion_code
    study.full_clean()
    with transaction.atomic():
        study.save()
    return study


def _anchors_expand(anchors: Sequence[str], points: int) -> list[str]:
    labels = [str(a).strip() for a in anchors]
    if not labels:
        return [""] * points
    if len(labels) == 2 and points > 2:
        return [labels[0], *[""] * (points - 2), labels[1]]
    if len(labels) != points:
        raise ValidationError(
            f"give one anchor label per point ({points}) or two (lowest, highest), "
            f"not {len(labels)}"
        )
    return labels


def question_add(
    *,
    study: Study,
    key: str,
    prompt: str,
    points: int = 5,
    anchors: Sequence[str] = (),
    audio: bool = True,
    order: int | None = None,
) -> Question:
    """Return a new question of the study (anchors: one per point, or lowest and highest)."""
    with transaction.atomic():
        study = Study.objects.select_for_update().get(pk=study.pk)
        if study.participants.exists():
            raise ValidationError("questions cannot change once participants have started")
        if order is None:
            order = study.questions.count()
        question = Question(
            study=study,
            key=key,
            prompt=prompt,
            points=points,
            anchors=_anchors_expand(anchors, points) if points in (5, 7) else list(anchors),
            audio=audio,
            order=order,
        )
        question.full_clean()
        question.save()
        return question


def study_open(*, study: Study) -> Study:
    """Return the study open for participants; ValidationError if it has no question or clip."""
    with transaction.atomic():
        study = Study.objects.select_for_update().get(pk=study.pk)
        problems = []
        if not study.questions.exists():
            problems.append("add at least one question")
        if not study.stimuli.exists():
            problems.append("add at least one stimulus")
        pending = study.stimulus_generations.filter(status__in=StimulusGeneration.PENDING).count()
        if pending:
            problems.append(
                f"{pending} stimul{'us is' if pending == 1 else 'i are'} still being generated "
                "(wait for the worker, or remove them)"
            )
        if problems:
            raise ValidationError(f"study {study.slug} cannot open: {'; '.join(problems)}")
        study.status = Study.Status.OPEN
        study.opened_at = study.opened_at or timezone.now()
        study.closed_at = None
        study.save(update_fields=["status", "opened_at", "closed_at"])
        return study


def study_close(*, study: Study) -> Study:
    """Return the study closed: no new participant may start (started ones may finish)."""
    with transaction.atomic():
        study = Study.objects.select_for_update().get(pk=study.pk)
        study.status = Study.Status.CLOSED
        study.closed_at = timezone.now()
        study.save(update_fields=["status", "closed_at"])
        return study


# ---------------------------------------------------------------- reading a take's sources


@contextlib.contextmanager
def _local_path(stored: FieldFile, suffix: str) -> Iterator[Path]:
    """Yield a filesystem path of a stored file (a temporary copy for remote storages)."""
    try:
        yield Path(stored.path)
        return
    except NotImplementedError:
        pass
    handle, name = tempfile.mkstemp(suffix=suffix)
    try:
        with os.fdopen(handle, "wb") as sink, stored.open("rb") as source:
            shutil.copyfileobj(source, sink, 1 << 20)
        yield Path(name)
    finally:
        os.unlink(name)


def _take_file(take: Take, kind: str) -> FieldFile:
    stored = take.files.filter(kind=kind).first()
    if stored is None:
        raise ValidationError(f"take {take.stem} has no {kind} file")
    return stored.file


def _take_motion(take: Take) -> BvhMotion:
    with _local_path(_take_file(take, TakeFile.Kind.BVH), ".bvh") as path:
        return read_bvh(path)


def _take_audio(take: Take) -> Audio:
    with _local_path(_take_file(take, TakeFile.Kind.WAV), ".wav") as path:
        return read_wav(path)


def take_semantic_scores(take: Take, project: AnnotationProject | None) -> np.ndarray:
    """Return the take's fused semantic score per frame at 15 fps (zeros without labels)."""
    n_frames = fusion.frame_count(take.duration, BEAT_LABEL_FPS)
    if project is None:
        return np.zeros(n_frames)
    rated = project_annotations(project, fps=BEAT_LABEL_FPS, take=take)
    if not rated:
        return np.zeros(n_frames)
    (ratings,) = rated
    fused = fusion.fuse_semantic(ratings.segments, n_frames=ratings.n_frames, fps=BEAT_LABEL_FPS)
    return np.asarray(fused.score, dtype=np.float64)


@dataclass
class TakeData:
    """A take's parsed sources for building several clips: motion, audio, fused labels."""

    take: Take
    motion: BvhMotion
    audio: Audio
    scores: np.ndarray


def take_data_load(study: Study, take: Take) -> TakeData:
    """Return the take's motion, audio and fused semantic scores (the study's label project)."""
    try:
        motion, audio = _take_motion(take), _take_audio(take)
    except FormatError as error:
        raise ValidationError(str(error)) from error
    return TakeData(take, motion, audio, take_semantic_scores(take, study.label_project))


@dataclass
class _Sources:
    """What every stimulus of one take window needs: ground truth, audio, labels."""

    take: Take
    start: float
    end: float
    whole: BvhMotion
    target: BvhMotion
    audio: Audio
    semantic: np.ndarray


def _sources(
    study: Study, take: Take, start: float, end: float, data: TakeData | None = None
) -> _Sources:
    try:
        clips.window_check(float(start), float(end), take.duration)
    except clips.ClipError as error:
        raise ValidationError(str(error)) from error
    if data is None or data.take.pk != take.pk:
        data = take_data_load(study, take)
    try:
        target = clips.motion_window(data.motion, start, end)
        audio = clips.audio_window(data.audio, start, end)
    except clips.ClipError as error:
        raise ValidationError(str(error)) from error
    semantic = clips.semantic_window(data.scores, start, end)
    return _Sources(take, float(start), float(end), data.motion, target, audio, semantic)


# ---------------------------------------------------------------- stimuli


def _stimulus_store(
    *,
    study: Study,
    sources: _Sources,
    method: str,
    kind: str,
    motion: BvhMotion | None,
    params: dict | None = None,
    motion_take: Take | None = None,
    video: File | None = None,
    video_name: str = "",
) -> Stimulus:
    """Return the stimulus written with its playback data, audio window and metrics."""
    method = method.strip()
    if not method:
        raise ValidationError("a stimulus needs a method label")
    stimulus = Stimulus(
        study=study,
        method=method,
        kind=kind,
        take=sources.take,
        motion_take=motion_take,
        start=sources.start,
        end=sources.end,
        source_segment=clips.segment_key(sources.take.stem, sources.start, sources.end),
        params=params or {},
    )
    stimulus.full_clean(exclude=["audio"], validate_unique=False, validate_constraints=False)
    if Stimulus.objects.filter(
        study=study, method=method, source_segment=stimulus.source_segment
    ).exists():
        raise ValidationError(
            f"{study.slug} already has a {method!r} clip of {stimulus.source_segment}"
        )
    duration = sources.end - sources.start
    if motion is not None:
        stimulus.metrics = clips.clip_metrics(
            motion, sources.target, sources.audio, sources.semantic
        )
    stored: list[FieldFile] = []

    def put(field: str, name: str, content: File) -> None:
        getattr(stimulus, field).save(name, content, save=False)
        stored.append(getattr(stimulus, field))

    try:
        with transaction.atomic():
            with tempfile.TemporaryDirectory() as scratch:
                wav_path = Path(scratch) / "audio.wav"
                write_wav(sources.audio, wav_path)
                put("audio", "audio.wav", ContentFile(wav_path.read_bytes()))
                if motion is not None:
                    positions, skeleton = playback_data(motion, duration)
                    put("playback_motion", "playback.f32", ContentFile(positions))
                    put("playback_skeleton", "skeleton.json", ContentFile(skeleton))
                    bvh_path = Path(scratch) / "motion.bvh"
                    write_bvh(motion, bvh_path)
                    put("motion_bvh", "motion.bvh", ContentFile(bvh_path.read_bytes()))
            if video is not None:
                put("video", f"video{Path(video_name).suffix.lower()}", video)
            stimulus.save()
    except IntegrityError:
        for field_file in stored:
            if field_file.name:
                field_file.storage.delete(field_file.name)
        raise ValidationError(
            f"{study.slug} already has a {method!r} clip of {stimulus.source_segment}"
        ) from None
    except BaseException:
        # Storage is not transactional: remove what this attempt wrote.
        for field_file in stored:
            if field_file.name:
                field_file.storage.delete(field_file.name)
        raise
    return stimulus


def stimulus_add_ground_truth(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    method: str = "ground_truth",
    data: TakeData | None = None,
) -> Stimulus:
    """Return a clip of the take's own motion over the window (its metrics are the ceiling)."""
    sources = _sources(study, take, start, end, data)
    return _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.GROUND_TRUTH,
        motion=sources.target,
    )


def stimulus_add_noisy(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    sigma: float = clips.DEFAULT_NOISE_DEGREES,
    seed: int = 0,
    method: str = "noisy",
    data: TakeData | None = None,
) -> Stimulus:
    """Return a clip of the ground truth with Gaussian noise (sigma degrees) on its rotations."""
    sources = _sources(study, take, start, end, data)
    try:
        motion = clips.noisy_motion(sources.target, sigma=float(sigma), seed=int(seed))
    except clips.ClipError as error:
        raise ValidationError(str(error)) from error
    return _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.NOISY,
        motion=motion,
        params={"sigma_degrees": float(sigma), "seed": int(seed)},
    )


def stimulus_add_mean_pose(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    method: str = "mean_pose",
    data: TakeData | None = None,
) -> Stimulus:
    """Return a clip that holds the take's mean pose still for the whole window."""
    sources = _sources(study, take, start, end, data)
    motion = clips.mean_pose_motion(sources.target, sources.whole)
    return _stimulus_store(
        study=study, sources=sources, method=method, kind=Stimulus.Kind.MEAN_POSE, motion=motion
    )


def _mismatch_partner(take: Take, length: float, whole: BvhMotion) -> Take:
    candidates = Take.objects.exclude(pk=take.pk).filter(duration__gte=length)
    if take.projects.exists():
        # Prefer takes of the same projects (the same speakers' recordings).
        near = candidates.filter(projects__in=take.projects.all()).distinct()
        candidates = near if near.exists() else candidates
    for other in candidates.order_by("stem"):
        if other.joint_count == whole.n_joints and other.stem > take.stem:
            return other
    for other in candidates.order_by("stem"):
        if other.joint_count == whole.n_joints:
            return other
    raise ValidationError(f"no other take with this skeleton lasts {length:g} s or more")


def stimulus_add_mismatched(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    motion_take: Take | None = None,
    method: str = "mismatched",
    data: TakeData | None = None,
) -> Stimulus:
    """Return a clip of another take's motion played with this take's speech over the window."""
    sources = _sources(study, take, start, end, data)
    length = sources.end - sources.start
    if motion_take is None:
        motion_take = _mismatch_partner(take, length, sources.whole)
    if motion_take.pk == take.pk:
        raise ValidationError("a mismatched clip needs the motion of another take")
    other = _take_motion(motion_take)
    if not clips.skeletons_match(other, sources.whole):
        raise ValidationError(f"{motion_take.stem} has another skeleton than {take.stem}")
    # The same window of the other take when it is long enough, else its beginning.
    other_start = sources.start if sources.end <= motion_take.duration else 0.0
    if other_start + length > motion_take.duration + 1e-6:
        raise ValidationError(f"{motion_take.stem} is shorter than the window ({length:g} s)")
    try:
        window = clips.motion_window(other, other_start, other_start + length)
    except clips.ClipError as error:
        raise ValidationError(str(error)) from error
    motion = clips.motion_fit(window, sources.target.n_frames, sources.target.fps)
    return _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.MISMATCHED,
        motion=motion,
        motion_take=motion_take,
        params={"motion_take": motion_take.stem, "motion_start": other_start},
    )


def _read_uploaded_bvh(upload: File | str | os.PathLike) -> BvhMotion:
    try:
        if isinstance(upload, str | os.PathLike):
            return read_bvh(upload)
        with tempfile.TemporaryDirectory() as scratch:
            path = Path(scratch) / "upload.bvh"
            with open(path, "wb") as sink:
                for chunk in upload.chunks() if hasattr(upload, "chunks") else [upload.read()]:
                    sink.write(chunk)
            return read_bvh(path)
    except FormatError as error:
        raise ValidationError(f"the BVH cannot be read: {error}") from error


def _check_skeleton(motion: BvhMotion, whole: BvhMotion, stem: str) -> None:
    if motion.joint_names != whole.joint_names:
        raise ValidationError(f"the BVH's skeleton differs from the take {stem}'s")


def stimulus_add_generated(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    bvh: File | str | os.PathLike,
    method: str,
    source: str = "",
) -> Stimulus:
    """Return a clip cut from a BVH of the whole take (e.g. a model run's generated motion)."""
    sources = _sources(study, take, start, end)
    generated = _read_uploaded_bvh(bvh)
    _check_skeleton(generated, sources.whole, take.stem)
    if generated.duration + UPLOAD_LENGTH_TOLERANCE_S < sources.end:
        raise ValidationError(
            f"the BVH lasts {generated.duration:g} s and does not reach the window's end"
        )
    try:
        window = clips.motion_window(generated, sources.start, sources.end)
    except clips.ClipError as error:
        raise ValidationError(str(error)) from error
    motion = clips.motion_fit(window, sources.target.n_frames, sources.target.fps)
    return _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.GENERATED,
        motion=motion,
        params={"source": source or getattr(bvh, "name", str(bvh))},
    )


def stimulus_add_uploaded_bvh(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    bvh: File | str | os.PathLike,
    method: str,
) -> Stimulus:
    """Return a clip from a BVH covering exactly the window (its time 0 is the window's start)."""
    sources = _sources(study, take, start, end)
    uploaded = _read_uploaded_bvh(bvh)
    _check_skeleton(uploaded, sources.whole, take.stem)
    length = sources.end - sources.start
    if abs(uploaded.duration - length) > UPLOAD_LENGTH_TOLERANCE_S:
        raise ValidationError(f"the BVH lasts {uploaded.duration:g} s but the window {length:g} s")
    motion = clips.motion_fit(uploaded, sources.target.n_frames, sources.target.fps)
    return _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.UPLOADED_BVH,
        motion=motion,
        params={"source": getattr(bvh, "name", str(bvh))},
    )


def stimulus_add_video(
    *,
    study: Study,
    take: Take,
    start: float,
    end: float,
    video: File,
    method: str,
    bvh: File | str | os.PathLike | None = None,
) -> Stimulus:
    """Return a video clip played on the window's audio; metrics only with the clip's BVH."""
    name = getattr(video, "name", "") or ""
    if Path(name).suffix.lower() not in VIDEO_SUFFIXES:
        raise ValidationError(f"a video must be one of {', '.join(VIDEO_SUFFIXES)}")
    sources = _sources(study, take, start, end)
    motion = None
    if bvh is not None:
        motion = clips.motion_fit(
            _read_uploaded_bvh(bvh), sources.target.n_frames, sources.target.fps
        )
        _check_skeleton(motion, sources.whole, take.stem)
    stimulus = _stimulus_store(
        study=study,
        sources=sources,
        method=method,
        kind=Stimulus.Kind.VIDEO,
        motion=None,
        video=video,
        video_name=name,
        params={"source": name},
    )
    if motion is not None:
        stimulus.metrics = clips.clip_metrics(
            motion, sources.target, sources.audio, sources.semantic
        )
        stimulus.save(update_fields=["metrics"])
    return stimulus


BASELINE_KINDS = (
    Stimulus.Kind.GROUND_TRUTH,
    Stimulus.Kind.MISMATCHED,
    Stimulus.Kind.NOISY,
    Stimulus.Kind.MEAN_POSE,
)


def stimulus_add_baseline(
    *,
    study: Study,
    kind: str,
    take: Take,
    start: float,
    end: float,
    method: str = "",
    data: TakeData | None = None,
) -> Stimulus:
    """Return a clip of one baseline kind (ground truth, mismatched, noisy, mean pose)."""
    adders: dict[str, Callable[..., Stimulus]] = {
        Stimulus.Kind.GROUND_TRUTH: stimulus_add_ground_truth,
        Stimulus.Kind.MISMATCHED: stimulus_add_mismatched,
        Stimulus.Kind.NOISY: stimulus_add_noisy,
        Stimulus.Kind.MEAN_POSE: stimulus_add_mean_pose,
    }
    if kind not in adders:
        raise ValidationError(f"{kind!r} is not a baseline; upload a BVH or a video for it")
    return adders[kind](
        study=study, take=take, start=start, end=end, method=method or kind, data=data
    )


def stimuli_add_baselines(
    *,
    study: Study,
    take: Take,
    windows: Sequence[tuple[float, float]],
    kinds: Sequence[str] = BASELINE_KINDS,
) -> list[Stimulus]:
    """Return clips of every baseline kind over every window of a take (sources read once)."""
    data = take_data_load(study, take)
    return [
        stimulus_add_baseline(study=study, kind=kind, take=take, start=start, end=end, data=data)
        for start, end in windows
        for kind in kinds
    ]


# ---------------------------------------------------------------- stimuli generated by a model run

GENERATION_TASK_PATH = "studies.tasks.stimulus_generate"
# A generation whose worker stopped is started again at most this many times.
GENERATION_MAX_RESUMES = 2


class _Superseded(Exception):
    """The generation was requeued while this worker was still making it."""


def stimulus_generation_enqueue(*, generation_id: int) -> None:
    """Queue the generation task (the default queue: one take's inference on a CPU)."""
    from studies.tasks import stimulus_generate

    stimulus_generate.enqueue(generation_id=generation_id)


def stimulus_generation_queue(
    *,
    study: Study,
    model_run: ModelRun,
    take: Take,
    start: float,
    end: float,
    method: str = "",
    created_by=None,
) -> StimulusGeneration:
    """Return a generation of the run's clip of the window, queued for the task worker on commit.

    ValidationError when the run has not finished, its snapshot lacks the take, the window does
    not fit the take, or the study has (or is making) a clip of this method and segment.
    """
    try:
        model_run_take_check(run=model_run, stem=take.stem)
        clips.window_check(float(start), float(end), take.duration)
    except ValueError as error:
        raise ValidationError(str(error)) from error
    method = (method or f"camn-run-{model_run.pk}").strip()
    segment = clips.segment_key(take.stem, float(start), float(end))
    try:
        with transaction.atomic():
            # The study's lock orders this with study_open, which refuses pending generations.
            Study.objects.select_for_update().get(pk=study.pk)
            if Stimulus.objects.filter(study=study, method=method, source_segment=segment).exists():
                raise ValidationError(f"{study.slug} already has a {method!r} clip of {segment}")
            generation = StimulusGeneration.objects.create(
                study=study,
                model_run=model_run,
                take=take,
                start=float(start),
                end=float(end),
                method=method,
                source_segment=segment,
                progress="waiting for the task worker",
                created_by=created_by,
            )
            transaction.on_commit(lambda: stimulus_generation_enqueue(generation_id=generation.pk))
    except IntegrityError:
        raise ValidationError(
            f"{study.slug} is already generating a {method!r} clip of {segment}"
        ) from None
    return generation


def _stimulus_files_delete(stimulus: Stimulus) -> None:
    for field in ("audio", "playback_motion", "playback_skeleton", "motion_bvh", "video"):
        stored = getattr(stimulus, field)
        if stored:
            stored.storage.delete(stored.name)


def stimulus_generation_execute(*, generation_id: int) -> StimulusGeneration | None:
    """Return the generation after running the model over the take and cutting the clip (ready:
    its stimulus is in the study) or with the error that stopped it; None if it was removed."""
    try:
        claimed = execution_claim(
            StimulusGeneration.objects.select_related("study", "take", "model_run"),
            generation_id,
        )
    except StimulusGeneration.DoesNotExist:
        logger.info("stimulus generation %s was removed before it started", generation_id)
        return None
    if claimed is None:
        logger.warning("stimulus generation %s is not queued; not running it again", generation_id)
        return StimulusGeneration.objects.get(pk=generation_id)
    generation, attempt = claimed
    run = generation.model_run
    with execution_running(generation, attempt) as current:
        try:
            current.update(
                progress=f"generating the whole take {generation.take.stem} with run {run.pk}"
            )
            try:
                bvh = model_run_generate_take(run=run, stem=generation.take.stem)
            except ValueError as error:
                raise ValidationError(str(error)) from error
            current.update(progress="cutting the clip and computing its metrics")
            stimulus = None
            with transaction.atomic():
                stimulus = stimulus_add_generated(
                    study=generation.study,
                    take=generation.take,
                    start=generation.start,
                    end=generation.end,
                    bvh=bvh,
                    method=generation.method,
                    source=f"model run {run.pk}",
                )
                finished = current.filter(status=StimulusGeneration.Status.RUNNING).update(
                    status=StimulusGeneration.Status.DONE,
                    stimulus=stimulus,
                    progress="",
                    finished_at=timezone.now(),
                )
                if not finished:
                    raise _Superseded
        except _Superseded:
            if stimulus is not None:
                _stimulus_files_delete(stimulus)
            logger.warning("stimulus generation %s was requeued meanwhile", generation.pk)
        except ValidationError as error:
            current.update(
                status=StimulusGeneration.Status.FAILED,
                error="; ".join(error.messages),
                progress="",
                finished_at=timezone.now(),
            )
        except Exception as error:  # the study page shows the failure
            logger.exception("stimulus generation %s failed", generation.pk)
            current.update(
                status=StimulusGeneration.Status.FAILED,
                error=f"{type(error).__name__}: {error}\n\n{traceback.format_exc(limit=8)}",
                progress="",
                finished_at=timezone.now(),
            )
    generation.refresh_from_db()
    return generation


def stimulus_generation_remove(*, generation: StimulusGeneration) -> None:
    """Delete a queued or failed generation; ValidationError when it is generating or ready."""
    with transaction.atomic():
        deleted, _ = StimulusGeneration.objects.filter(
            pk=generation.pk,
            status__in=[StimulusGeneration.Status.QUEUED, StimulusGeneration.Status.FAILED],
        ).delete()
    if not deleted:
        raise ValidationError(
            "only a queued or failed generation can be removed (this one is generating or ready)"
        )


def stimulus_generations_recover(
    *, stale_after: timedelta = STALE_AFTER
) -> list[StimulusGeneration]:
    """Return the running generations whose worker stopped, each queued again or failed."""
    return executions_recover(
        rows=StimulusGeneration.objects.all(),
        task_path=GENERATION_TASK_PATH,
        id_kwarg="generation_id",
        activity="generation",
        noun="stimulus generation",
        max_resumes=GENERATION_MAX_RESUMES,
        requeue=lambda pk: stimulus_generation_enqueue(generation_id=pk),
        stale_after=stale_after,
    )
