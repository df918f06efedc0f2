from django.contrib import admin

from annotator.models import AnnotationProject, ImportJob, Take, TakeFile, Word


class TakeFileInline(admin.TabularInline):
    model = TakeFile
    extra = 0
    readonly_fields = ("kind", "file", "size", "sha256")


@admin.register(Take)
class TakeAdmin(admin.ModelAdmin):
    list_display = ("stem", "speaker_name", "language", "duration", "joint_count", "imported_at")
    search_fields = ("stem", "speaker_name")
    inlines = [TakeFileInline]


@admin.register(AnnotationProject)
class AnnotationProjectAdmin(admin.ModelAdmin):
    list_display = ("slug", "name", "kind", "raters_per_take")
    filter_horizontal = ("annotators",)


@admin.register(ImportJob)
class ImportJobAdmin(admin.ModelAdmin):
    list_display = ("pk", "project", "status", "done", "total", "created_at")


@admin.register(Word)
class WordAdmin(admin.ModelAdmin):
    list_display = ("text", "take", "index", "start", "end")
    ordering = ("take", "index")
