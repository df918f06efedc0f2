from django.contrib import admin

from studies.models import Participant, Question, Rating, Stimulus, Study, Trial


class QuestionInline(admin.TabularInline):
    model = Question
    extra = 0
    ordering = ("order", "pk")


@admin.register(Study)
class StudyAdmin(admin.ModelAdmin):
    list_display = ("slug", "title", "status", "clips_per_participant", "attention_checks")
    list_filter = ("status",)
    search_fields = ("slug", "title")
    inlines = [QuestionInline]


@admin.register(Stimulus)
class StimulusAdmin(admin.ModelAdmin):
    list_display = ("study", "method", "kind", "source_segment", "created_at")
    ordering = ("study", "source_segment", "method")
    list_filter = ("study", "kind")
    search_fields = ("method", "source_segment")
    readonly_fields = ("uid", "metrics", "source_segment", "created_at")


class TrialInline(admin.TabularInline):
    model = Trial
    extra = 0
    can_delete = False
    fields = (
        "seq", "position", "part", "stimulus", "muted", "is_attention", "expected_value",
        "attention_passed", "shown_at", "played_at", "play_seconds", "rated_at",
    )  # fmt: skip
    readonly_fields = fields
    ordering = ("seq",)


@admin.register(Participant)
class ParticipantAdmin(admin.ModelAdmin):
    list_display = (
        "pk",
        "study",
        "external_id",
        "status",
        "stage",
        "attention_failures",
        "started_at",
    )
    list_filter = ("study", "status", "stage")
    search_fields = ("external_id", "external_session_id")
    readonly_fields = ("token", "started_at")
    inlines = [TrialInline]
    ordering = ("study", "started_at")


@admin.register(Rating)
class RatingAdmin(admin.ModelAdmin):
    list_display = ("trial", "question", "value", "created_at")
    ordering = ("trial__participant", "trial__seq", "question__order", "question")
    list_filter = ("question__study",)
