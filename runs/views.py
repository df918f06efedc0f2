"""Staff pages of model runs: list and start, live progress, results beside the active run,
what each number was computed at and on, and the run's files."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.admin.views.decorators import staff_member_required
from django.http import FileResponse, Http404, HttpRequest, HttpResponse, JsonResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.views.decorators.http import require_POST

from annotator.models import AnnotationProject
from common.worker_recovery import execution_is_stale
from core_model.camn.evaluation import METRICS
from core_model.plots.training import history_svg
from runs import selectors
from runs.forms import ModelRunForm
from runs.models import ModelRun, ModelRunEvaluation
from runs.services import (
    checkpoint_epoch,
    model_run_activate,
    model_run_create,
    model_run_evaluation_request,
    model_runs_recover,
    selected_epoch,
)

_PENDING = (ModelRunEvaluation.Status.QUEUED, ModelRunEvaluation.Status.RUNNING)


@staff_member_required
def run_list(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug, kind=AnnotationProject.Kind.SEMANTIC)
    form = ModelRunForm(request.POST or None, project=project)
    if request.method == "POST" and form.is_valid():
        try:
            run = model_run_create(
                project=project,
                user=request.user,
                config=form.cleaned_data["config"],
                epochs=form.cleaned_data["epochs"],
                fine_tune=form.cleaned_data["start"] == "fine_tune",
                emotion_project=form.cleaned_data["emotion_project"],
            )
        except ValueError as error:
            form.add_error(None, str(error))
        else:
            return redirect("runs:run_detail", run_id=run.pk)
    context = {
        "project": project,
        "runs": selectors.runs_overview(project),
        "form": form,
        "metrics": {m.key: m for m in METRICS},
    }
    return render(request, "runs/run_list.html", context)


@staff_member_required
def run_detail(request: HttpRequest, run_id: int) -> HttpResponse:
    run = get_object_or_404(
        ModelRun.objects.select_related("project", "emotion_project", "init_from"), pk=run_id
    )
    active = ModelRun.objects.filter(project=run.project, is_active=True).first()
    columns = selectors.run_columns(run, active)
    evaluated = columns[0].evaluated
    last = checkpoint_epoch(run) if run.status == ModelRun.Status.DONE else None
    last_evaluation = next((c.evaluation for c in columns if c.evaluation is not None), None)
    history = selectors.run_history(run)
    marks = []
    if evaluated.get("epoch"):
        marks.append((evaluated["epoch"], f"evaluated: {evaluated['rule_label']}", "#1d2330"))
    if last_evaluation is not None and last is not None:
        marks.append((last, "evaluated: last epoch", "#98a2b3"))
    return render(
        request,
        "runs/run_detail.html",
        {
            "run": run,
            "active": active,
            "columns": columns,
            "rows": selectors.metric_rows(columns),
            "evaluated": evaluated,
            "data": selectors.run_data_statement(run),
            "history_svg": history_svg(history, marks=marks) if history else "",
            "last_epoch": last,
            "can_evaluate_last": (
                last is not None
                and last != selected_epoch(run)
                and (
                    last_evaluation is None
                    or last_evaluation.status == ModelRunEvaluation.Status.FAILED
                )
            ),
            "evaluating": any(c.status in _PENDING for c in columns),
            "test_takes": sorted((run.metrics.get("takes") or {}).items()),
            "finished": run.status in (ModelRun.Status.DONE, ModelRun.Status.FAILED),
            "stale": execution_is_stale(run),
        },
    )


@staff_member_required
def run_progress(request: HttpRequest, run_id: int) -> JsonResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    return JsonResponse(
        {
            "status": run.status,
            "progress": run.progress,
            "error": run.error,
            "heartbeat_at": run.heartbeat_at.isoformat() if run.heartbeat_at else None,
            "attempts": run.attempts,
            "interruptions": run.interruptions,
        }
    )


@staff_member_required
@require_POST
def run_recover(request: HttpRequest, run_id: int) -> HttpResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    recovered = {r.pk: r for r in model_runs_recover()}
    if run.pk in recovered:
        messages.warning(
            request,
            f"Run {run.pk}'s worker had stopped; the run is now {recovered[run.pk].status}.",
        )
    else:
        messages.info(request, f"Run {run.pk}'s worker is still reporting; nothing was changed.")
    return redirect("runs:run_detail", run_id=run.pk)


@staff_member_required
@require_POST
def run_activate(request: HttpRequest, run_id: int) -> HttpResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    try:
        model_run_activate(run=run)
    except ValueError as error:
        messages.error(request, str(error))
    else:
        messages.success(request, f"Run {run.pk} is now the active model.")
    return redirect("runs:run_detail", run_id=run.pk)


@staff_member_required
@require_POST
def run_evaluate_last(request: HttpRequest, run_id: int) -> HttpResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    try:
        model_run_evaluation_request(run=run, user=request.user)
    except ValueError as error:
        messages.error(request, str(error))
    else:
        messages.success(
            request, f"Run {run.pk}'s last epoch is queued for evaluation on the test split."
        )
    return redirect("runs:run_detail", run_id=run.pk)


@staff_member_required
def run_checkpoint(request: HttpRequest, run_id: int, which: str) -> FileResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    path = selectors.run_checkpoint_file(run, which)
    if path is None:
        raise Http404("the run has no such checkpoint")
    return FileResponse(
        path.open("rb"), as_attachment=True, filename=f"run-{run.pk:05d}-{which}-{path.name}"
    )


@staff_member_required
def run_test_take(request: HttpRequest, run_id: int, which: str, stem: str) -> FileResponse:
    run = get_object_or_404(ModelRun, pk=run_id)
    path = selectors.run_test_file(run, which, stem)
    if path is None:
        raise Http404("the run's evaluation has no such generated take")
    return FileResponse(
        path.open("rb"),
        as_attachment=True,
        filename=f"run-{run.pk:05d}-{which}-{stem}.bvh",
        content_type="text/plain; charset=utf-8",
    )
