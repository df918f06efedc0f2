from django.apps import AppConfig


class RunsConfig(AppConfig):
    name = "runs"
    label = "runs"
    verbose_name = "Model runs"

    def ready(self) -> None:
        from common.worker_recovery import recoverer_register
        from runs.services import model_run_evaluations_recover, model_runs_recover

        recoverer_register(
            model_runs_recover,
            lambda run: f"Model run {run.pk}: the worker had stopped; now {run.status}.",
        )
        recoverer_register(
            model_run_evaluations_recover,
            lambda evaluation: (
                f"Evaluation {evaluation.pk} of model run {evaluation.run_id}: the worker had "
                f"stopped; now {evaluation.status}."
            ),
        )
