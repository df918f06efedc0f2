from django.apps import AppConfig


class StudiesConfig(AppConfig):
    name = "studies"
    verbose_name = "Likert user studies"

    def ready(self) -> None:
        from common.worker_recovery import recoverer_register
        from studies.services import stimulus_generations_recover

        recoverer_register(
            stimulus_generations_recover,
            lambda generation: (
                f"Stimulus generation {generation.pk}: the worker had stopped; "
                f"now {generation.status}."
            ),
        )
