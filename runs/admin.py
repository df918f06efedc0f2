from django.contrib import admin

from runs.models import ModelRun, ModelRunEvaluation


@admin.register(ModelRun)
class ModelRunAdmin(admin.ModelAdmin):
    list_display = ("pk", "project", "config", "status", "is_active", "created_at")
    list_filter = ("status", "config")


@admin.register(ModelRunEvaluation)
class ModelRunEvaluationAdmin(admin.ModelAdmin):
    list_display = ("pk", "run", "checkpoint", "status", "created_at")
    ordering = ("run", "created_at")
    list_filter = ("status", "checkpoint")
