"""Takes (recordings in BEAT format), their words, and annotation projects."""

from __future__ import annotations

import secrets
import uuid

from django.conf import settings
from django.core.validators import MaxValueValidator, MinValueValidator
from django.db import models
from django.db.models import Q

from common.worker_recovery import WorkerExecution
from core_model.formats import EMOTION_CLASS_MAX, SEM_LEVEL_MAX


def take_upload_path(instance: TakeFile, filename: str) -> str:
    """Return the storage path of one of a take's files: takes/<stem>/<filename>."""
    return f"takes/{instance.take.stem}/{filename}"


class Take(models.Model):
    """One recording: motion, audio and word alignment sharing a stem."""

    stem = models.CharField(max_length=200, unique=True)
    speaker_id = models.PositiveSmallIntegerField(null=True, blank=True)
    speaker_name = models.CharField(max_length=100, blank=True)
    recording_type = models.PositiveSmallIntegerField(null=True, blank=True)
    language = models.CharField(max_length=20, blank=True)
    is_conversation = models.BooleanField(null=True, blank=True)
    duration = models.FloatField(help_text="Seconds: the shortest of the modalities.")
    fps = models.FloatField(help_text="Motion frames per second of the BVH.")
    frame_count = models.PositiveIntegerField()
    joint_count = models.PositiveSmallIntegerField()
    has_beat_skeleton = models.BooleanField(
        default=False, help_text="All of BEAT's 47 training joints are present by name."
    )
    audio_sample_rate = models.PositiveIntegerField()
    playback_fps = models.FloatField(default=30.0)
    content_hash = models.CharField(max_length=64, help_text="SHA-256 over the source files.")
    warnings = models.JSONField(default=list, blank=True)
    imported_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["stem"]

    def __str__(self) -> str:
        return self.stem


class TakeFile(models.Model):
    """A stored file of a take: a source modality, a label file or derived playback data."""

    class Kind(models.TextChoices):
        BVH = "bvh", "Motion (BVH)"
        WAV = "wav", "Audio (WAV)"
        TEXTGRID = "textgrid", "Word alignment (TextGrid)"
        FACIAL = "facial", "Facial blendshapes (JSON)"
        VIDEO = "video", "Video"
        SEM = "sem", "Semantic labels (BEAT sem)"
        EMO = "emo", "Emotion labels (BEAT emo)"
        PLAYBACK_MOTION = "playback_motion", "Playback joint positions (float32)"
        PLAYBACK_SKELETON = "playback_skeleton", "Playback skeleton (JSON)"
        PEAKS = "peaks", "Waveform peaks (JSON)"

    take = models.ForeignKey(Take, on_delete=models.CASCADE, related_name="files")
    kind = models.CharField(max_length=20, choices=Kind.choices)
    file = models.FileField(upload_to=take_upload_path, max_length=300)
    size = models.PositiveBigIntegerField()
    sha256 = models.CharField(max_length=64)

    class Meta:
        constraints = [models.UniqueConstraint(fields=["take", "kind"], name="one_file_per_kind")]

    def __str__(self) -> str:
        return f"{self.take.stem} {self.kind}"


class Word(models.Model):
    """One word occurrence of a take's transcript (keywords point at these, not at strings)."""

    take = models.ForeignKey(Take, on_delete=models.CASCADE, related_name="words")
    index = models.PositiveIntegerField()
    start = models.FloatField()
    end = models.FloatField()
    text = models.CharField(max_length=200)

    class Meta:
        constraints = [models.UniqueConstraint(fields=["take", "index"], name="one_word_per_index")]

    def __str__(self) -> str:
        return f"{self.text} [{self.start:.3f}–{self.end:.3f}]"


def _join_token() -> str:
    return secrets.token_urlsafe(24)


def _completion_code() -> str:
    return secrets.token_hex(4).upper()


class AnnotationProject(models.Model):
    """A set of takes that raters annotate for one kind of label."""

    class Kind(models.TextChoices):
        SEMANTIC = "semantic", "Semantic gestures"
        EMOTION = "emotion", "Emotion"

    slug = models.SlugField(max_length=100, unique=True)
    name = models.CharField(max_length=200)
    kind = models.CharField(max_length=20, choices=Kind.choices)
    raters_per_take = models.PositiveSmallIntegerField(default=3, validators=[MinValueValidator(1)])
    keywords_required_from_level = models.PositiveSmallIntegerField(
        null=True,
        blank=True,
        default=2,
        validators=[MaxValueValidator(SEM_LEVEL_MAX)],
        help_text="Semantic segments of this level or higher need a keyword; empty = never.",
    )
    allow_overlaps = models.BooleanField(
        default=False,
        help_text="Whether one rater's segments may overlap (edges may always touch).",
    )
    quota = models.PositiveIntegerField(
        default=10, help_text="The most (non-gold) takes one rater annotates in this project."
    )
    lease_minutes = models.PositiveIntegerField(
        default=120, help_text="A started take returns to the pool after this long without saves."
    )
    qualification_threshold = models.FloatField(
        default=0.5,
        validators=[MinValueValidator(-1.0), MaxValueValidator(1.0)],
        help_text="Agreement with gold needed (frame presence κ for semantic, accuracy for emotion).",
    )
    join_token = models.CharField(max_length=64, unique=True, default=_join_token)
    completion_code = models.CharField(max_length=32, default=_completion_code)
    takes = models.ManyToManyField(Take, through="ProjectTake", related_name="projects")
    annotators = models.ManyToManyField(
        settings.AUTH_USER_MODEL, blank=True, related_name="annotation_projects"
    )
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        ordering = ["slug"]

    def __str__(self) -> str:
        return self.slug


class ProjectTake(models.Model):
    project = models.ForeignKey(AnnotationProject, on_delete=models.CASCADE)
    take = models.ForeignKey(Take, on_delete=models.CASCADE)
    added_at = models.DateTimeField(auto_now_add=True)
    gold_assignment = models.OneToOneField(
        "Assignment",
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        related_name="gold_for",
        help_text="A staff annotation of this take used as gold for qualification.",
    )

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["project", "take"], name="take_once_per_project")
        ]

    def __str__(self) -> str:
        return f"{self.project_id}:{self.take_id}"

    @property
    def is_gold(self) -> bool:
        return self.gold_assignment_id is not None


class ImportJob(WorkerExecution):
    """A browser upload of takes, imported by the task worker with progress; a job whose
    worker was killed is resumed (services.import_jobs_recover)."""

    project = models.ForeignKey(AnnotationProject, on_delete=models.CASCADE, related_name="imports")
    upload_dir = models.CharField(max_length=500)
    total = models.PositiveIntegerField(default=0)
    done = models.PositiveIntegerField(default=0)
    report = models.JSONField(default=list, blank=True)

    class Meta:
        ordering = ["-created_at"]

    def __str__(self) -> str:
        return f"import {self.pk} ({self.status})"


class Assignment(models.Model):
    """One rater's annotation of one take in one project."""

    class Status(models.TextChoices):
        ACTIVE = "active", "In progress"
        SUBMITTED = "submitted", "Submitted"
        RELEASED = "released", "Released (lease expired or reset)"

    class Purpose(models.TextChoices):
        WORK = "work", "Annotation"
        QUALIFICATION = "qualification", "Qualification on a gold take"
        GOLD = "gold", "Staff reference annotation"

    project = models.ForeignKey(
        AnnotationProject, on_delete=models.CASCADE, related_name="assignments"
    )
    take = models.ForeignKey(Take, on_delete=models.CASCADE, related_name="assignments")
    rater = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="assignments"
    )
    purpose = models.CharField(max_length=20, choices=Purpose.choices, default=Purpose.WORK)
    status = models.CharField(max_length=20, choices=Status.choices, default=Status.ACTIVE)
    leased_until = models.DateTimeField(null=True, blank=True)
    active_seconds = models.FloatField(default=0.0)
    started_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)
    submitted_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["project", "take", "rater"], name="one_assignment_per_rater_and_take"
            )
        ]
        indexes = [models.Index(fields=["project", "status"])]

    def __str__(self) -> str:
        return f"{self.rater} on {self.take} ({self.status})"


class Segment(models.Model):
    """A rater's time segment: a semantic gesture (level, keywords) or an emotion."""

    class Flag(models.TextChoices):
        NONE = "", "—"
        HABIT = "habit", "habit"
        NEED_CUT = "need_cut", "need_cut"

    id = models.UUIDField(primary_key=True, default=uuid.uuid4, editable=False)
    assignment = models.ForeignKey(Assignment, on_delete=models.CASCADE, related_name="segments")
    start = models.FloatField()
    end = models.FloatField()
    related = models.BooleanField(null=True, blank=True)
    level = models.PositiveSmallIntegerField(
        null=True, blank=True, validators=[MaxValueValidator(SEM_LEVEL_MAX)]
    )
    flag = models.CharField(max_length=10, choices=Flag.choices, default="", blank=True)
    emotion = models.PositiveSmallIntegerField(
        null=True, blank=True, validators=[MaxValueValidator(EMOTION_CLASS_MAX)]
    )
    keywords = models.ManyToManyField(Word, blank=True, related_name="segments")
    version = models.PositiveIntegerField(default=1)
    deleted = models.BooleanField(default=False)
    created_at = models.DateTimeField(auto_now_add=True)
    updated_at = models.DateTimeField(auto_now=True)

    class Meta:
        indexes = [models.Index(fields=["assignment", "deleted", "start"])]

    def __str__(self) -> str:
        return f"{self.start:.3f}–{self.end:.3f} ({self.id})"


class RaterProfile(models.Model):
    """How a crowd rater joined, and their qualification per project."""

    class Source(models.TextChoices):
        LINK = "link", "Join link"
        PROLIFIC = "prolific", "Prolific"
        MTURK = "mturk", "MTurk"
        INVITE = "invite", "Invited by staff"

    user = models.OneToOneField(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="rater_profile"
    )
    source = models.CharField(max_length=20, choices=Source.choices, default=Source.LINK)
    # Exactly as the crowd platform sent it: it, not the username, identifies the worker.
    external_id = models.CharField(max_length=200, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["source", "external_id"],
                condition=~Q(external_id=""),
                name="one_rater_per_external_id",
            )
        ]

    def __str__(self) -> str:
        return f"{self.user} ({self.source})"


class Qualification(models.Model):
    """A rater's result on a project's gold takes."""

    class Status(models.TextChoices):
        PENDING = "pending", "Pending"
        PASSED = "passed", "Passed"
        FAILED = "failed", "Failed"

    project = models.ForeignKey(
        AnnotationProject, on_delete=models.CASCADE, related_name="qualifications"
    )
    rater = models.ForeignKey(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="qualifications"
    )
    status = models.CharField(max_length=20, choices=Status.choices, default=Status.PENDING)
    score = models.FloatField(null=True, blank=True)
    details = models.JSONField(default=dict, blank=True)
    decided_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["project", "rater"], name="one_qualification_per_rater")
        ]

    def __str__(self) -> str:
        return f"{self.rater} on {self.project}: {self.status}"
