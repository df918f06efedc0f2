"""Staff pages of the studies app: parse, check permission, call a service or selector, render."""

from __future__ import annotations

import io

from django.contrib import messages
from django.contrib.admin.views.decorators import staff_member_required
from django.core.exceptions import ValidationError
from django.http import Http404, HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.urls import reverse
from django.views.decorators.http import require_POST

from common.http_ranges import ranged_file_response
from studies import planning, selectors, services
from studies.export import study_export_csv
from studies.forms import PowerForm, QuestionForm, StimulusForm, StudyForm
from studies.models import Stimulus, StimulusGeneration, Study
from studies.report import analysis_sections, study_analysis_report

# Simulated participants one planner request may cost (simulations × Σ participants): about a
# second on the 2-core box (docs/BENCHMARKS.md); `manage.py study_power` has no limit.
PLAN_PAGE_BUDGET = 400_000
_MEDIA = {
    "motion": "playback_motion",
    "skeleton": "playback_skeleton",
    "audio": "audio",
    "video": "video",
    "bvh": "motion_bvh",
}


def _form_errors(form, error: ValidationError) -> None:
    if hasattr(error, "error_dict"):
        for field, errors in error.message_dict.items():
            form.add_error(field if field in form.fields else None, errors)
    else:
        for message in error.messages:
            form.add_error(None, message)


@staff_member_required
def study_list(request: HttpRequest) -> HttpResponse:
    return render(request, "studies/study_list.html", {"studies": selectors.studies_overview()})


@staff_member_required
def study_new(request: HttpRequest) -> HttpResponse:
    form = StudyForm(request.POST or None)
    if request.method == "POST" and form.is_valid():
        try:
            study = services.study_create(created_by=request.user, **form.cleaned_data)
        except ValidationError as error:
            _form_errors(form, error)
        else:
            messages.success(request, f"Study {study.slug} created; add questions and stimuli.")
            return redirect("studies:detail", slug=study.slug)
    return render(request, "studies/study_new.html", {"form": form})


@staff_member_required
def study_detail(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study.objects.select_related("label_project"), slug=slug)
    start_url = request.build_absolute_uri(reverse("studies:start", args=[study.slug]))
    context = {
        "study": study,
        "questions": study.questions.order_by("order", "pk"),
        "stimuli": selectors.study_stimuli(study),
        "generations": study.stimulus_generations.select_related("take", "stimulus").order_by(
            "-created_at"
        ),
        "generating": study.stimulus_generations.filter(
            status__in=StimulusGeneration.PENDING
        ).exists(),
        "methods": selectors.study_methods(study),
        "counts": selectors.study_participant_counts(study),
        "start_url": start_url,
        "prolific_url": start_url
        + "?PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}&SESSION_ID={{%SESSION_ID%}}",
        "question_form": QuestionForm(),
        "stimulus_form": StimulusForm(),
    }
    return render(request, "studies/study_detail.html", context)


@staff_member_required
def question_add_page(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    form = QuestionForm(request.POST or None)
    if request.method == "POST" and form.is_valid():
        try:
            services.question_add(study=study, **form.cleaned_data)
        except ValidationError as error:
            _form_errors(form, error)
        else:
            messages.success(request, f"Question {form.cleaned_data['key']} added.")
            return redirect("studies:detail", slug=study.slug)
    return render(request, "studies/question_add.html", {"study": study, "form": form})


def _stimulus_from_form(study: Study, data: dict, user) -> Stimulus | StimulusGeneration:
    kind = data["kind"]
    common = {
        "study": study,
        "take": data["take"],
        "start": data["start"],
        "end": data["end"],
        "method": data["method"] or kind,
    }
    if kind == Stimulus.Kind.GENERATED and data.get("model_run") and not data.get("bvh"):
        # Inference runs in the task worker, not under this request's timeout.
        return services.stimulus_generation_queue(
            **{**common, "method": data["method"]}, model_run=data["model_run"], created_by=user
        )
    if kind == Stimulus.Kind.GENERATED:
        return services.stimulus_add_generated(bvh=data["bvh"], **common)
    if kind == Stimulus.Kind.UPLOADED_BVH:
        return services.stimulus_add_uploaded_bvh(bvh=data["bvh"], **common)
    if kind == Stimulus.Kind.VIDEO:
        return services.stimulus_add_video(video=data["video"], bvh=data["bvh"], **common)
    if kind == Stimulus.Kind.MISMATCHED:
        return services.stimulus_add_mismatched(motion_take=data["motion_take"], **common)
    if kind == Stimulus.Kind.NOISY and data.get("sigma"):
        return services.stimulus_add_noisy(sigma=data["sigma"], **common)
    return services.stimulus_add_baseline(kind=kind, **common)


@staff_member_required
def stimulus_add(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    form = StimulusForm(request.POST or None, request.FILES or None)
    if request.method == "POST" and form.is_valid():
        try:
            stimulus = _stimulus_from_form(study, form.cleaned_data, request.user)
        except ValidationError as error:
            _form_errors(form, error)
        else:
            if isinstance(stimulus, StimulusGeneration):
                messages.success(
                    request,
                    f"Stimulus {stimulus.method} {stimulus.source_segment} is queued: the task "
                    "worker generates it; it can be shown to participants once it is ready.",
                )
            else:
                messages.success(request, f"Stimulus {stimulus} added.")
            return redirect("studies:detail", slug=study.slug)
    return render(request, "studies/stimulus_add.html", {"study": study, "form": form})


@staff_member_required
@require_POST
def stimulus_generation_remove_view(
    request: HttpRequest, slug: str, generation_id: int
) -> HttpResponse:
    generation = get_object_or_404(StimulusGeneration, study__slug=slug, pk=generation_id)
    try:
        services.stimulus_generation_remove(generation=generation)
    except ValidationError as error:
        messages.error(request, "; ".join(error.messages))
    else:
        messages.success(request, f"Generation of {generation} removed.")
    return redirect("studies:detail", slug=slug)


@staff_member_required
@require_POST
def study_status(request: HttpRequest, slug: str, action: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    try:
        if action == "open":
            services.study_open(study=study)
        elif action == "close":
            services.study_close(study=study)
        else:
            raise Http404("unknown action")
    except ValidationError as error:
        messages.error(request, "; ".join(error.messages))
    else:
        messages.success(request, f"Study {study.slug}: {action}.")
    return redirect("studies:detail", slug=study.slug)


@staff_member_required
def stimulus_media(request: HttpRequest, slug: str, stimulus_id: int, kind: str) -> HttpResponse:
    if kind not in _MEDIA:
        raise Http404("unknown media")
    stimulus = get_object_or_404(Stimulus, study__slug=slug, pk=stimulus_id)
    stored = getattr(stimulus, _MEDIA[kind])
    if not stored:
        raise Http404("this stimulus has no such file")
    return ranged_file_response(request, stored.open("rb"), name=stored.name)


@staff_member_required
def stimulus_preview(request: HttpRequest, slug: str, stimulus_id: int) -> HttpResponse:
    stimulus = get_object_or_404(
        Stimulus.objects.select_related("study", "take"), study__slug=slug, pk=stimulus_id
    )
    media = lambda kind: reverse("studies:stimulus_media", args=[slug, stimulus.pk, kind])  # noqa: E731
    config = {
        "duration": stimulus.duration,
        "muted": False,
        "played": True,
        "preview": True,
        "audio": media("audio"),
        "video": media("video") if stimulus.video else None,
        "motion": media("motion") if stimulus.playback_motion else None,
        "skeleton": media("skeleton") if stimulus.playback_skeleton else None,
        "played_url": None,
        "csrf_token": "",
    }
    return render(
        request,
        "studies/stimulus_preview.html",
        {"stimulus": stimulus, "study": stimulus.study, "config": config},
    )


@staff_member_required
def study_analysis_page(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    include_incomplete = request.GET.get("incomplete") == "1"
    report = study_analysis_report(study, include_incomplete=include_incomplete)
    context = {
        "study": study,
        "report": report,
        "sections": analysis_sections(report, study),
        "include_incomplete": include_incomplete,
    }
    return render(request, "studies/study_analysis.html", context)


@staff_member_required
def study_export(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    buffer = io.StringIO()
    study_export_csv(study, buffer)
    response = HttpResponse(buffer.getvalue(), content_type="text/csv; charset=utf-8")
    response["Content-Disposition"] = f'attachment; filename="{study.slug}-ratings.csv"'
    return response


@staff_member_required
def study_plan(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    form = PowerForm(
        {**PowerForm.defaults(study), **request.GET.dict()}, study=study, budget=PLAN_PAGE_BUDGET
    )
    result, error = None, ""
    if form.is_valid():
        try:
            result = planning.study_power(study, **form.plan_options())
        except ValueError as failure:
            error = str(failure)
    context = {
        "study": study,
        "form": form,
        "result": result,
        "error": error,
        "plot_svg": planning.power_plot(result) if result else "",
        "rows": planning.power_rows(result) if result else [],
        "assumptions": planning.assumption_rows(result) if result else [],
    }
    return render(request, "studies/study_plan.html", context)
