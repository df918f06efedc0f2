"""Background tasks of model runs (run by `manage.py db_worker`); each calls a service."""

from django_tasks import task


@task()
def model_run_train(*, run_id: int) -> str:
    """Return the final status of a model run after training it."""
    from runs.services import model_run_execute

    return model_run_execute(run_id=run_id).status


@task()
def model_run_evaluate(*, evaluation_id: int) -> str:
    """Return the final status of a run's evaluation at another checkpoint after computing it."""
    from runs.services import model_run_evaluation_execute

    return model_run_evaluation_execute(evaluation_id=evaluation_id).status
