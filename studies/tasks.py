"""Background tasks of studies (run by `manage.py db_worker`); each calls a service."""

from django_tasks import task


@task()
def stimulus_generate(*, generation_id: int) -> str:
    """Return the final status of a stimulus generation after running the model and cutting it."""
    from studies.services import stimulus_generation_execute

    generation = stimulus_generation_execute(generation_id=generation_id)
    return generation.status if generation is not None else "removed"
