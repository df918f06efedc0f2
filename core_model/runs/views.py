"""Staff pages of model runs: list and start, live progress, results beside the active run."""

from __future__ import annotations

from django.contrib import messages
from django.contrib.admin.views.decorators import staff_member_required
from django.http import HttpRequest, HttpResponse, JsonResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.views.decorators.http import require_POST

from annotator.models import AnnotationProject
from config.worker_recovery import execution_is_stale
from core_model.runs.forms import ModelRunForm
from core_model.runs.models import ModelRun
from core_model.runs.services import model_run_activate, model_run_create, model_runs_recover

COMPARED = ("fgd", "srgr", "srgr_mean", "pck", "beat_align", "l1_diversity")


@staff_member_required
def run_list(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug, kind="semantic")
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
    runs = ModelRun.objects.filter(project=project).select_related("init_from")
    return render(request, "runs/run_list.html", {"project": project, "runs": runs, "form": form})


@staff_member_required
def run_detail(request: HttpRequest, run_id: int) -> HttpResponse:
    run = get_object_or_404(ModelRun.objects.select_related("project", "init_from"), pk=run_id)
    active = ModelRun.objects.filter(project=run.project, is_active=True).first()
    rows = [
        {
            "key": key,
            "this": run.metrics.get(key),
            "active": active.metrics.get(key) if active and active.pk != run.pk else None,
        }
        for key in COMPARED
    ]
    return render(
        request,
        "runs/run_detail.html",
        {
            "run": run,
            "active": active,
            "rows": rows,
            "finished": run.status in ("done", "failed"),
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
