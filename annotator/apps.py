from django.apps import AppConfig


class AnnotatorConfig(AppConfig):
    name = "annotator"
    verbose_name = "Annotation"

    def ready(self) -> None:
        from django.core import checks

        from annotator import system_checks
        from annotator.services import import_jobs_recover
        from common.worker_recovery import recoverer_register

        checks.register(system_checks.check_static_vendor_libraries)
        checks.register(system_checks.check_media_root_writable)
        recoverer_register(
            import_jobs_recover,
            lambda job: f"Import job {job.pk}: the worker had stopped; now {job.status}.",
        )
