"""HTML views of the annotator app: parse, check permission, call a service, render."""

from __future__ import annotations

import shutil
import tempfile
import uuid
from pathlib import Path

from django.conf import settings
from django.contrib import messages as django_messages
from django.contrib.admin.views.decorators import staff_member_required
from django.contrib.auth import get_user_model
from django.contrib.auth import login as auth_login
from django.contrib.auth.decorators import login_required
from django.core.exceptions import ValidationError
from django.http import FileResponse, Http404, HttpRequest, HttpResponse
from django.middleware.csrf import get_token
from django.shortcuts import get_object_or_404, redirect, render
from django.urls import reverse
from django.views.decorators.http import require_POST

from annotator import selectors
from annotator.forms import RaterInviteForm, TakeUploadForm
from annotator.models import AnnotationProject, Assignment, ImportJob, TakeFile
from annotator.selectors import project_annotations
from annotator.selectors.agreement import (
    DEFAULT_RESAMPLES,
    counts_text,
    interval_text,
    project_agreement_report_cached,
)
from annotator.services import (
    AssignmentReadOnly,
    ExportError,
    assignment_gold_start,
    assignment_next,
    assignment_reassign,
    assignment_release,
    assignment_reopen,
    import_job_create,
    import_jobs_recover,
    labels_export,
    project_annotators_add,
    project_get_or_create,
    project_take_gold_set,
    rater_join,
    raters_invite,
)
from annotator.uploads import UploadError, upload_extract_zip, upload_paths, upload_store_files
from common.http_ranges import ranged_file_response
from common.spreadsheet import csv_writer
from common.worker_recovery import execution_is_stale
from core_model.formats import BEAT_LABEL_FPS
from core_model.labels import fusion
from core_model.plots import svg as plots

_DOWNLOADABLE = {choice for choice, _ in TakeFile.Kind.choices}


@login_required
def home(request: HttpRequest) -> HttpResponse:
    projects = selectors.projects_visible_to(request.user)
    return render(request, "annotator/home.html", {"projects": projects})


@login_required
def project_detail(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(selectors.projects_visible_to(request.user), slug=slug)
    takes = selectors.project_takes(project)
    return render(request, "annotator/project_detail.html", {"project": project, "takes": takes})


@login_required
def take_file(request: HttpRequest, take_id: int, kind: str) -> HttpResponse:
    if kind not in _DOWNLOADABLE:
        raise Http404("unknown file kind")
    stored = selectors.take_file_for_user(user=request.user, take_id=take_id, kind=kind)
    if stored is None:
        raise Http404("no such file")
    return ranged_file_response(
        request, stored.file.open("rb"), name=stored.file.name, etag=stored.sha256
    )


# Multipart headers, the other fields and the JSON list of paths of a folder of thousands of files.
UPLOAD_FORM_OVERHEAD = 4 * 2**20


def _declared_length(request: HttpRequest) -> int:
    try:
        return max(int(request.META.get("CONTENT_LENGTH") or 0), 0)
    except ValueError:
        return 0


@staff_member_required
def take_upload(request: HttpRequest) -> HttpResponse:
    limit_mib = settings.GESTURELAB_MAX_UPLOAD_BYTES // 2**20
    declared = _declared_length(request) if request.method == "POST" else 0
    if declared > settings.GESTURELAB_MAX_UPLOAD_BYTES + UPLOAD_FORM_OVERHEAD:
        # Refused before Django spools the body to temporary files: a 100 GB post fills no disk.
        size_mib = declared / 2**20
        django_messages.error(
            request, f"the upload is {size_mib:.0f} MiB, over the {limit_mib} MiB limit"
        )
        context = {"form": TakeUploadForm(), "limit_mib": limit_mib}
        return render(request, "annotator/take_upload.html", context, status=413)
    form = TakeUploadForm(request.POST or None, request.FILES or None)
    if request.method == "POST" and form.is_valid():
        upload_dir = Path(settings.VAR_DIR) / "uploads" / uuid.uuid4().hex
        upload_dir.mkdir(parents=True)
        try:
            limit = settings.GESTURELAB_MAX_UPLOAD_BYTES
            if form.cleaned_data["archive"]:
                upload_extract_zip(form.cleaned_data["archive"], upload_dir, max_bytes=limit)
            else:
                paths = upload_paths(form.cleaned_data["paths"])
                upload_store_files(form.cleaned_data["files"], paths, upload_dir, max_bytes=limit)
            # After the files pass their checks: a refused upload creates no project either.
            project, _ = project_get_or_create(
                slug=form.cleaned_data["project"], kind=form.cleaned_data["kind"]
            )
        except (UploadError, ValidationError, ValueError) as error:
            shutil.rmtree(upload_dir, ignore_errors=True)
            messages = error.messages if isinstance(error, ValidationError) else [str(error)]
            for message in messages:
                form.add_error(None, message)
        except BaseException:
            shutil.rmtree(upload_dir, ignore_errors=True)  # a failed upload leaves no files
            raise
        else:
            job = import_job_create(project=project, user=request.user, upload_dir=upload_dir)
            return redirect("annotator:import_job", job_id=job.pk)
    return render(request, "annotator/take_upload.html", {"form": form, "limit_mib": limit_mib})


@staff_member_required
def import_job(request: HttpRequest, job_id: int) -> HttpResponse:
    job = get_object_or_404(ImportJob.objects.select_related("project"), pk=job_id)
    finished = job.status in (ImportJob.Status.DONE, ImportJob.Status.FAILED)
    failed = sum(1 for row in job.report if row["status"] == "failed")
    return render(
        request,
        "annotator/import_job.html",
        {
            "job": job,
            "finished": finished,
            "failed": failed,
            "project": job.project,
            "stale": execution_is_stale(job),
        },
    )


@staff_member_required
@require_POST
def import_job_recover(request: HttpRequest, job_id: int) -> HttpResponse:
    job = get_object_or_404(ImportJob, pk=job_id)
    recovered = {found.pk: found for found in import_jobs_recover()}
    if job.pk in recovered:
        django_messages.warning(
            request,
            f"Import {job.pk}'s worker had stopped; the job is now {recovered[job.pk].status}.",
        )
    else:
        django_messages.info(
            request, f"Import {job.pk}'s worker is still reporting; nothing was changed."
        )
    return redirect("annotator:import_job", job_id=job.pk)


@login_required
def work(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(selectors.projects_visible_to(request.user), slug=slug)
    result = assignment_next(project=project, rater=request.user)
    if result.assignment is not None:
        return redirect("annotator:tool", assignment_id=result.assignment.pk)
    return render(
        request,
        "annotator/work_end.html",
        {"project": project, "state": result.state, "completion_code": result.completion_code},
    )


@login_required
def tool(request: HttpRequest, assignment_id: int) -> HttpResponse:
    assignment = selectors.assignment_visible_to(request.user, assignment_id)
    if assignment is None:
        raise Http404("no such assignment")
    read_only = (
        assignment.rater_id != request.user.pk or assignment.status == Assignment.Status.SUBMITTED
    )
    config = {
        "assignment_id": assignment.pk,
        "api_base": "/api/",
        "read_only": read_only,
        "csrf_token": get_token(request),
        "next_url": reverse("annotator:work", args=[assignment.project.slug]),
        "user": request.user.username,
    }
    return render(request, "annotator/tool.html", {"assignment": assignment, "tool_config": config})


def join(request: HttpRequest, token: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, join_token=token)
    external = request.GET.get("PROLIFIC_PID") or request.GET.get("workerId") or ""
    source = "prolific" if request.GET.get("PROLIFIC_PID") else "mturk" if external else "link"
    if request.user.is_authenticated and not external:
        user = request.user
        project_annotators_add(project=project, users=[user])
    else:
        try:
            user = rater_join(project=project, source=source, external_id=external)
        except ValidationError as error:
            return render(
                request,
                "annotator/join_error.html",
                {"message": "; ".join(error.messages)},
                status=400,
            )
        auth_login(request, user, backend="django.contrib.auth.backends.ModelBackend")
    return redirect("annotator:work", slug=project.slug)


@staff_member_required
def project_progress_page(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    progress = selectors.project_progress(project)
    join_url = request.build_absolute_uri(reverse("annotator:join", args=[project.join_token]))
    return render(
        request,
        "annotator/project_progress.html",
        {"project": project, "progress": progress, "join_url": join_url},
    )


@staff_member_required
@require_POST
def assignment_action(request: HttpRequest, assignment_id: int, action: str) -> HttpResponse:
    assignment = get_object_or_404(Assignment.objects.select_related("project"), pk=assignment_id)
    try:
        if action == "release":
            assignment_release(assignment=assignment)
        elif action == "reopen":
            assignment_reopen(assignment=assignment)
        elif action == "gold":
            project_take_gold_set(assignment=assignment)
        elif action == "reassign":
            rater = get_object_or_404(get_user_model(), username=request.POST.get("username", ""))
            assignment_reassign(assignment=assignment, rater=rater)
        else:
            raise Http404("unknown action")
    except AssignmentReadOnly as error:
        django_messages.error(request, str(error))
    else:
        django_messages.success(request, f"{action}: {assignment}")
    return redirect("annotator:project_progress", slug=assignment.project.slug)


@staff_member_required
@require_POST
def gold_start(request: HttpRequest, slug: str, take_id: int) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    take = get_object_or_404(project.takes, pk=take_id)
    assignment = assignment_gold_start(project=project, take=take, user=request.user)
    return redirect("annotator:tool", assignment_id=assignment.pk)


@staff_member_required
def raters_invite_view(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    form = RaterInviteForm(request.POST or None, request.FILES or None)
    if request.method == "POST" and form.is_valid():
        try:
            created = raters_invite(project=project, csv_text=form.cleaned_data["csv_text"])
        except ValidationError as error:
            for message in error.messages:
                form.add_error(None, message)
        else:
            response = HttpResponse(content_type="text/csv")
            response["Content-Disposition"] = f'attachment; filename="{slug}-raters.csv"'
            writer = csv_writer(response)
            writer.writerow(["username", "password", "login_url"])
            login_url = request.build_absolute_uri(reverse("login"))
            for username, password in created:
                writer.writerow([username, password, login_url])
            return response
    return render(request, "annotator/raters_invite.html", {"project": project, "form": form})


@staff_member_required
def labels_download(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    mode = request.GET.get("mode", "product")
    with_media = request.GET.get("with_media") == "1"
    try:
        fps = float(request.GET.get("fps", str(BEAT_LABEL_FPS)))
    except ValueError:
        return HttpResponse("fps must be a number", status=400)
    Path(settings.VAR_DIR).mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="export-", dir=settings.VAR_DIR))
    try:
        labels_export(
            projects=[project], out_dir=scratch / slug, fps=fps, mode=mode, with_media=with_media
        )
        archive = shutil.make_archive(str(scratch / slug), "zip", root_dir=scratch, base_dir=slug)
        handle = open(archive, "rb")  # noqa: SIM115 - FileResponse closes it after streaming
    except ExportError as error:
        return HttpResponse(str(error), status=400, content_type="text/plain")
    finally:
        # Whatever happened, the scratch folder goes; an open handle keeps the zip readable
        # until it is sent.
        shutil.rmtree(scratch, ignore_errors=True)
    return FileResponse(handle, as_attachment=True, filename=f"{slug}-labels.zip")


@staff_member_required
def project_agreement(request: HttpRequest, slug: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    # The same resamples and seed as `manage.py agreement SLUG --json` by default.
    report = project_agreement_report_cached(project, resamples=DEFAULT_RESAMPLES)
    rows = [
        {
            "key": key,
            "measure": report["measures"][key],
            "value": value,
            "ci": report["ci"].get(key, {}),
            "n": counts_text(report["measures"][key].get("n", {})),
            "reason": report["reasons"].get(key, ""),
        }
        for key, value in report["pooled"].items()
    ]
    take_keys = list(report["pooled"])[:4]
    take_rows = [
        {
            "stem": stem,
            "raters": numbers["raters"],
            "cells": [
                {"value": numbers.get(key), "n": counts_text(numbers["n"].get(key, {}))}
                for key in take_keys
            ],
        }
        for stem, numbers in report["takes"].items()
    ]
    rater_rows = [
        row
        | {
            "percent_interval": interval_text(row.get("percent_ci")),
            "kappa_interval": interval_text(row.get("kappa_ci")),
        }
        for row in report["per_rater"]
    ]
    context = {
        "project": project,
        "report": report,
        "rows": rows,
        "take_columns": [report["measures"][key] for key in take_keys],
        "take_rows": take_rows,
        "rater_rows": rater_rows,
        "rater_svg": plots.rater_bars(report["per_rater"], threshold=report["flag_below"]),
        "confusion_svg": (
            plots.confusion_heatmap(report["confusion"]["labels"], report["confusion"]["matrix"])
            if report["confusion"]
            else ""
        ),
    }
    return render(request, "annotator/project_agreement.html", context)


@staff_member_required
def take_agreement(request: HttpRequest, slug: str, stem: str) -> HttpResponse:
    project = get_object_or_404(AnnotationProject, slug=slug)
    take = get_object_or_404(project.takes, stem=stem)
    (ratings,) = project_annotations(project, take=take)
    if project.kind == AnnotationProject.Kind.SEMANTIC:
        fused = fusion.fuse_semantic(ratings.segments, n_frames=ratings.n_frames).score
    else:
        fused = fusion.fuse_emotion(ratings.segments, n_frames=ratings.n_frames).label
    rows = [
        (name, list(zip(s.starts.tolist(), s.ends.tolist(), s.values.tolist(), strict=True)))
        for name, s in zip(ratings.raters, ratings.segments, strict=True)
    ]
    svg = plots.take_timeline(
        duration=take.duration,
        raters=rows,
        fused=fused if ratings.raters else None,
        fps=BEAT_LABEL_FPS,
        kind=project.kind,
    )
    report = project_agreement_report_cached(project, resamples=0)
    numbers = report["takes"].get(stem, {})
    rows = [
        {
            "key": key,
            "measure": measure,
            "value": numbers.get(key),
            "n": counts_text(numbers.get("n", {}).get(key, {})),
        }
        for key, measure in report["measures"].items()
        if key in numbers
    ]
    context = {
        "project": project,
        "take": take,
        "timeline_svg": svg,
        "raters": numbers.get("raters", []),
        "rows": rows,
    }
    return render(request, "annotator/take_agreement.html", context)
