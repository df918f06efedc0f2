"""Likert user studies on generated clips (docs/design/studies.md): studies, questions, stimuli, participants."""

from __future__ import annotations

import secrets
import uuid

from django.conf import settings
from django.core.exceptions import ValidationError
from django.core.validators import MaxValueValidator, MinValueValidator
from django.db import models
from django.db.models import Q

from annotator.models import AnnotationProject, Take
from common.worker_recovery import WorkerExecution


def _completion_code() -> str:
    return secrets.token_hex(4).upper()


def _participant_token() -> str:
    return secrets.token_urlsafe(24)


def stimulus_upload_path(instance: Stimulus, filename: str) -> str:
    """Return the storage path of one of a stimulus's files: studies/<slug>/<uid>/<filename>."""
    return f"studies/{instance.study.slug}/{instance.uid.hex}/{filename}"


class Study(models.Model):
    """A Likert study: instructions, consent, questions, stimuli and how participants finish."""

    class Status(models.TextChoices):
        DRAFT = "draft", "Draft"
        OPEN = "open", "Open"
        CLOSED = "closed", "Closed"

    slug = models.SlugField(max_length=100, unique=True)
    title = models.CharField(max_length=200)
    instructions = models.TextField(blank=True)
    consent_text = models.TextField(blank=True)
    clips_per_participant = models.PositiveSmallIntegerField(
        default=15, validators=[MinValueValidator(1), MaxValueValidator(500)]
    )
    attention_checks = models.PositiveSmallIntegerField(
        default=2,
        validators=[MaxValueValidator(50)],
        help_text="Attention clips inserted at random positions in every playlist.",
    )
    max_attention_failures = models.PositiveSmallIntegerField(
        default=2,
        validators=[MinValueValidator(1)],
        help_text="A participant who fails this many attention clips is excluded.",
    )
    max_fast_plays = models.PositiveSmallIntegerField(
        null=True,
        blank=True,
        help_text="Analysis rule: a participant with more fast plays than this (clips reported "
        "played sooner after the clip page was served than the clip lasts) counts as excluded "
        "in the analysis and the CSV. Empty = no such rule.",
    )
    completion_code = models.CharField(max_length=64, default=_completion_code)
    screened_out_code = models.CharField(
        max_length=64,
        blank=True,
        help_text="Given to excluded participants (e.g. Prolific's code for failed attention "
        "checks); empty = they get no code.",
    )
    redirect_url = models.CharField(
        max_length=500,
        blank=True,
        help_text="Where finished participants go; {code} is replaced by their code, e.g. "
        "https://app.prolific.com/submissions/complete?cc={code}. Empty = show the code.",
    )
    status = models.CharField(max_length=10, choices=Status.choices, default=Status.DRAFT)
    lease_minutes = models.PositiveIntegerField(
        default=120,
        validators=[MinValueValidator(1)],
        help_text="An unfinished playlist holds its clips this long after the last request.",
    )
    label_project = models.ForeignKey(
        AnnotationProject,
        null=True,
        blank=True,
        on_delete=models.SET_NULL,
        limit_choices_to={"kind": AnnotationProject.Kind.SEMANTIC},
        related_name="studies",
        help_text="The semantic project whose fused labels weight each clip's SRGR.",
    )
    created_by = models.ForeignKey(
        settings.AUTH_USER_MODEL, null=True, blank=True, on_delete=models.SET_NULL
    )
    created_at = models.DateTimeField(auto_now_add=True)
    opened_at = models.DateTimeField(null=True, blank=True)
    closed_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        ordering = ["slug"]
        verbose_name_plural = "studies"

    def __str__(self) -> str:
        return self.slug

    def clean(self) -> None:
        url = self.redirect_url.strip()
        if url and not url.startswith(("https://", "http://")):
            raise ValidationError({"redirect_url": "the redirect must be an http(s) URL"})
        self.redirect_url = url


class Question(models.Model):
    """One Likert item asked about every clip."""

    class Points(models.IntegerChoices):
        FIVE = 5, "5 points"
        SEVEN = 7, "7 points"

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="questions")
    key = models.SlugField(max_length=50, help_text="Short name used in exports and analysis.")
    prompt = models.CharField(max_length=500)
    points = models.PositiveSmallIntegerField(choices=Points.choices, default=Points.FIVE)
    anchors = models.JSONField(
        default=list, blank=True, help_text="One label per scale point ('' for none)."
    )
    audio = models.BooleanField(default=True, help_text="Play the clip with sound (else muted).")
    order = models.PositiveSmallIntegerField(default=0)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["study", "key"], name="question_key_once_per_study")
        ]

    def __str__(self) -> str:
        return f"{self.study.slug}:{self.key}"


class Stimulus(models.Model):
    """A clip shown to participants: a method's motion (or video) over a window of a take."""

    class Kind(models.TextChoices):
        GROUND_TRUTH = "ground_truth", "Ground truth (the take's motion)"
        GENERATED = "generated", "Generated (a BVH of the whole take, e.g. a model run)"
        UPLOADED_BVH = "uploaded_bvh", "Uploaded BVH of the window"
        VIDEO = "video", "Video"
        MISMATCHED = "mismatched", "Mismatched (another take's motion)"
        NOISY = "noisy", "Noisy (ground truth + Gaussian noise on rotations)"
        MEAN_POSE = "mean_pose", "Mean pose (the take's mean pose held still)"

    uid = models.UUIDField(default=uuid.uuid4, unique=True, editable=False)
    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="stimuli")
    method = models.CharField(max_length=100, help_text="The label compared in the analysis.")
    kind = models.CharField(max_length=20, choices=Kind.choices)
    take = models.ForeignKey(
        Take,
        on_delete=models.PROTECT,
        related_name="study_stimuli",
        help_text="The take whose speech plays and whose motion is the ground truth.",
    )
    motion_take = models.ForeignKey(
        Take,
        null=True,
        blank=True,
        on_delete=models.PROTECT,
        related_name="mismatched_stimuli",
        help_text="Mismatched clips: the take whose motion is shown.",
    )
    start = models.FloatField(help_text="Seconds into the take.")
    end = models.FloatField()
    source_segment = models.CharField(
        max_length=250, help_text="Take stem and window: no playlist holds one twice."
    )
    params = models.JSONField(default=dict, blank=True)
    playback_motion = models.FileField(upload_to=stimulus_upload_path, max_length=300, blank=True)
    playback_skeleton = models.FileField(upload_to=stimulus_upload_path, max_length=300, blank=True)
    audio = models.FileField(upload_to=stimulus_upload_path, max_length=300)
    motion_bvh = models.FileField(upload_to=stimulus_upload_path, max_length=300, blank=True)
    video = models.FileField(upload_to=stimulus_upload_path, max_length=300, blank=True)
    metrics = models.JSONField(default=dict, blank=True)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        verbose_name_plural = "stimuli"
        constraints = [
            models.UniqueConstraint(
                fields=["study", "method", "source_segment"], name="one_clip_per_method_and_segment"
            )
        ]

    def __str__(self) -> str:
        return f"{self.method} {self.source_segment}"

    @property
    def duration(self) -> float:
        """Return the clip's length in seconds."""
        return self.end - self.start


class StimulusGeneration(WorkerExecution):
    """A clip of a model run's motion that the task worker is making; its Stimulus exists (and
    can be shown to participants) only once it is ready."""

    class Status(models.TextChoices):
        QUEUED = "queued", "Pending (queued)"
        RUNNING = "running", "Pending (generating)"
        DONE = "done", "Ready"
        FAILED = "failed", "Failed"

    PENDING = (Status.QUEUED, Status.RUNNING)

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="stimulus_generations")
    model_run = models.ForeignKey(
        "runs.ModelRun", on_delete=models.CASCADE, related_name="stimulus_generations"
    )
    take = models.ForeignKey(Take, on_delete=models.PROTECT, related_name="stimulus_generations")
    start = models.FloatField()
    end = models.FloatField()
    method = models.CharField(max_length=100)
    source_segment = models.CharField(max_length=250)
    status = models.CharField(max_length=20, choices=Status.choices, default=Status.QUEUED)
    progress = models.CharField(max_length=200, blank=True)
    stimulus = models.OneToOneField(
        Stimulus, null=True, blank=True, on_delete=models.SET_NULL, related_name="generation"
    )

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["study", "method", "source_segment"],
                condition=Q(status__in=["queued", "running"]),
                name="one_pending_generation_per_clip",
            )
        ]

    def __str__(self) -> str:
        return f"{self.method} {self.source_segment} ({self.status})"


class Participant(models.Model):
    """One attempt at a study, addressed only by its unguessable token."""

    class Status(models.TextChoices):
        ACTIVE = "active", "In progress"
        COMPLETED = "completed", "Completed"
        EXCLUDED = "excluded", "Excluded (attention checks)"
        DECLINED = "declined", "Declined consent"

    class Stage(models.TextChoices):
        CONSENT = "consent", "Consent"
        INSTRUCTIONS = "instructions", "Instructions"
        DEMOGRAPHICS = "demographics", "About you"
        TRIALS = "trials", "Clips"
        DONE = "done", "Finished"

    class AgeRange(models.TextChoices):
        A18 = "18-24", "18–24"
        A25 = "25-34", "25–34"
        A35 = "35-44", "35–44"
        A45 = "45-54", "45–54"
        A55 = "55-64", "55–64"
        A65 = "65+", "65 or older"
        NONE = "none", "Prefer not to say"

    class Gender(models.TextChoices):
        WOMAN = "woman", "Woman"
        MAN = "man", "Man"
        NON_BINARY = "non-binary", "Non-binary"
        OTHER = "other", "Another gender"
        NONE = "none", "Prefer not to say"

    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="participants")
    token = models.CharField(max_length=64, unique=True, default=_participant_token)
    external_id = models.CharField(max_length=200, blank=True, help_text="PROLIFIC_PID.")
    external_study_id = models.CharField(max_length=200, blank=True, help_text="STUDY_ID.")
    external_session_id = models.CharField(max_length=200, blank=True, help_text="SESSION_ID.")
    status = models.CharField(max_length=12, choices=Status.choices, default=Status.ACTIVE)
    stage = models.CharField(max_length=12, choices=Stage.choices, default=Stage.CONSENT)
    age_range = models.CharField(max_length=10, choices=AgeRange.choices, blank=True)
    gender = models.CharField(max_length=12, choices=Gender.choices, blank=True)
    first_language = models.CharField(max_length=100, blank=True)
    attention_failures = models.PositiveSmallIntegerField(default=0)
    exclusion_reason = models.CharField(max_length=300, blank=True)
    user_agent = models.CharField(max_length=300, blank=True)
    leased_until = models.DateTimeField(null=True, blank=True)
    started_at = models.DateTimeField(auto_now_add=True)
    consented_at = models.DateTimeField(null=True, blank=True)
    instructions_at = models.DateTimeField(null=True, blank=True)
    demographics_at = models.DateTimeField(null=True, blank=True)
    finished_at = models.DateTimeField(null=True, blank=True)
    last_seen_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(
                fields=["study", "external_id"],
                condition=~Q(external_id=""),
                name="external_id_once_per_study",
            )
        ]
        indexes = [models.Index(fields=["study", "status"])]

    def __str__(self) -> str:
        return f"{self.study.slug} participant {self.pk} ({self.status})"


class Trial(models.Model):
    """One clip of a participant's playlist (or one part of it, when questions differ in sound)."""

    participant = models.ForeignKey(Participant, on_delete=models.CASCADE, related_name="trials")
    seq = models.PositiveSmallIntegerField(help_text="1-based order of the trial pages.")
    position = models.PositiveSmallIntegerField(help_text="1-based clip number shown.")
    part = models.PositiveSmallIntegerField(default=0)
    stimulus = models.ForeignKey(Stimulus, on_delete=models.PROTECT, related_name="trials")
    muted = models.BooleanField(default=False)
    is_attention = models.BooleanField(default=False)
    expected_value = models.PositiveSmallIntegerField(null=True, blank=True)
    attention_passed = models.BooleanField(null=True, blank=True)
    shown_at = models.DateTimeField(null=True, blank=True)
    played_at = models.DateTimeField(null=True, blank=True)
    play_seconds = models.FloatField(null=True, blank=True, help_text="Reported by the browser.")
    play_wall_seconds = models.FloatField(
        null=True, blank=True, help_text="Server time from first showing to the play event."
    )
    play_count = models.PositiveSmallIntegerField(default=0)
    rated_at = models.DateTimeField(null=True, blank=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["participant", "seq"], name="trial_seq_once"),
            models.UniqueConstraint(
                fields=["participant", "position", "part"], name="trial_position_part_once"
            ),
        ]
        indexes = [models.Index(fields=["stimulus", "is_attention"])]

    def __str__(self) -> str:
        return f"{self.participant_id} #{self.seq} {self.stimulus_id}"


class Rating(models.Model):
    """A participant's answer to one question about one trial's clip."""

    trial = models.ForeignKey(Trial, on_delete=models.CASCADE, related_name="ratings")
    question = models.ForeignKey(Question, on_delete=models.PROTECT, related_name="ratings")
    value = models.PositiveSmallIntegerField(validators=[MinValueValidator(1)])
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        constraints = [
            models.UniqueConstraint(fields=["trial", "question"], name="one_rating_per_question")
        ]

    def __str__(self) -> str:
        return f"{self.trial_id} {self.question_id}={self.value}"
