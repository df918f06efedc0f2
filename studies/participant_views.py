"""Participant pages (no account: the token in the URL is the key): parse, call a service, render.

Every page answers for the participant's current stage only; any other stage's URL redirects
to /s/<token>/, which sends them where they are, so a reload resumes and nothing is skipped.
"""

from __future__ import annotations

import json
import math
from functools import wraps
from urllib.parse import urlencode

from django.core.exceptions import ValidationError
from django.http import Http404, HttpRequest, HttpResponse, JsonResponse
from django.middleware.csrf import get_token
from django.shortcuts import get_object_or_404, redirect, render
from django.urls import reverse
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_http_methods, require_POST

from common.api_errors import domain_error_response
from common.envelope import error_response
from common.http_ranges import ranged_file_response
from studies import selectors
from studies.forms import DemographicsForm
from studies.media_keys import media_key_make, media_key_read
from studies.models import Participant, Stimulus, Study, Trial
from studies.services import (
    DuplicateParticipant,
    RatingRefused,
    StudyNotOpen,
    participant_consent,
    participant_current_seq,
    participant_current_trial,
    participant_demographics_submit,
    participant_instructions_done,
    participant_start,
    trial_play_record,
    trial_questions,
    trial_rate,
    trial_show,
)
from studies.throttle import client_address, throttled

_SESSION_KEY = "studies:{slug}"
_STAGE_URLS = {
    Participant.Stage.CONSENT: "participate:consent",
    Participant.Stage.INSTRUCTIONS: "participate:instructions",
    Participant.Stage.DEMOGRAPHICS: "participate:demographics",
    Participant.Stage.DONE: "participate:done",
}
_MEDIA = {
    "motion": "playback_motion",
    "skeleton": "playback_skeleton",
    "audio": "audio",
    "video": "video",
}


def _too_many(request: HttpRequest) -> HttpResponse:
    return render(
        request,
        "studies/participant_message.html",
        {"title": "Please slow down", "message": "Too many requests; wait a minute and reload."},
        status=429,
    )


def participant_page(view):
    """Resolve /s/<token>/ to its participant (404 for an unknown token) and throttle it."""

    @wraps(view)
    @never_cache
    def wrapper(request: HttpRequest, token: str, *args, **kwargs) -> HttpResponse:
        participant = selectors.participant_by_token(token)
        if participant is None:
            raise Http404("no such participant")
        if throttled("participant", token):
            return _too_many(request)
        return view(request, participant, *args, **kwargs)

    return wrapper


def _resume(participant: Participant, *, seq: int | None = None) -> HttpResponse:
    # seq: the current clip's number when the caller knows it (spares the query).
    if participant.stage == Participant.Stage.TRIALS:
        if seq is None:
            seq = participant_current_seq(participant)
        if seq is None:
            # Only an empty playlist gets here (its study lost every clip).
            return HttpResponse("No clips are available in this study.", status=503)
        return redirect("participate:trial", token=participant.token, seq=seq)
    return redirect(_STAGE_URLS[participant.stage], token=participant.token)


@never_cache
def start(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    if throttled("start", client_address(request)):
        return _too_many(request)
    session_key = _SESSION_KEY.format(slug=study.slug)
    external_id = request.GET.get("PROLIFIC_PID", "").strip()
    if not external_id:
        # Opening an anonymous link again in the same browser resumes instead of starting over.
        known = selectors.participant_by_token(request.session.get(session_key, ""))
        if (
            known is not None
            and known.study_id == study.pk
            and known.stage != Participant.Stage.DONE
        ):
            return redirect("participate:resume", token=known.token)
    try:
        participant = participant_start(
            study=study,
            external_id=external_id,
            external_study_id=request.GET.get("STUDY_ID", ""),
            external_session_id=request.GET.get("SESSION_ID", ""),
            user_agent=request.headers.get("User-Agent", ""),
        )
    except StudyNotOpen:
        return render(
            request,
            "studies/participant_message.html",
            {
                "study": study,
                "title": study.title,
                "message": "This study is not taking participants right now.",
            },
            status=403,
        )
    except DuplicateParticipant as duplicate:
        known = duplicate.participant
        # The same browser coming back by the same link resumes.
        if request.session.get(session_key) == known.token:
            return redirect("participate:resume", token=known.token)
        # Another browser of the same person: the platform sends the same session id again
        # (Prolific keeps SESSION_ID per submission), which a stranger with only the
        # participant id does not know.
        session_id = request.GET.get("SESSION_ID", "").strip()
        if session_id and session_id == known.external_session_id:
            request.session[session_key] = known.token
            if known.stage == Participant.Stage.DONE:
                return redirect("participate:done", token=known.token)
            return render(
                request,
                "studies/participant_resume.html",
                {
                    "study": study,
                    "resume_url": reverse("participate:resume", args=[known.token]),
                    "progress": selectors.participant_progress(known),
                },
                status=409,
            )
        return render(
            request,
            "studies/participant_message.html",
            {
                "study": study,
                "title": "You have already taken part",
                "message": "Our records show that this participant id has already started "
                "this study, and each person may take part only once. If you think this is a "
                "mistake, please contact the researchers through the recruiting platform.",
            },
            status=409,
        )
    request.session[session_key] = participant.token
    return redirect("participate:resume", token=participant.token)


@participant_page
def resume(request: HttpRequest, participant: Participant) -> HttpResponse:
    return _resume(participant)


@participant_page
@require_http_methods(["GET", "POST"])
def consent(request: HttpRequest, participant: Participant) -> HttpResponse:
    if participant.stage != Participant.Stage.CONSENT:
        return _resume(participant)
    if request.method == "POST":
        choice = request.POST.get("consent")
        if choice in ("yes", "no"):
            participant = participant_consent(participant=participant, agree=choice == "yes")
            return _resume(participant)
    return render(
        request, "studies/consent.html", {"participant": participant, "study": participant.study}
    )


@participant_page
@require_http_methods(["GET", "POST"])
def instructions(request: HttpRequest, participant: Participant) -> HttpResponse:
    if participant.stage != Participant.Stage.INSTRUCTIONS:
        return _resume(participant)
    if request.method == "POST":
        return _resume(participant_instructions_done(participant=participant))
    study = participant.study
    context = {
        "participant": participant,
        "study": study,
        "clips": study.clips_per_participant + study.attention_checks,
        "questions": study.questions.order_by("order", "pk"),
    }
    return render(request, "studies/instructions.html", context)


@participant_page
@require_http_methods(["GET", "POST"])
def demographics(request: HttpRequest, participant: Participant) -> HttpResponse:
    if participant.stage != Participant.Stage.DEMOGRAPHICS:
        return _resume(participant)
    form = DemographicsForm(request.POST or None)
    if request.method == "POST" and form.is_valid():
        try:
            participant = participant_demographics_submit(
                participant=participant, **form.cleaned_data
            )
        except ValidationError as error:
            for field, messages in error.message_dict.items():
                form.add_error(field if field in form.fields else None, messages)
        else:
            return _resume(participant)
    status = 400 if form.errors else 200
    return render(
        request,
        "studies/demographics.html",
        {"participant": participant, "study": participant.study, "form": form},
        status=status,
    )


def _trial_context(request: HttpRequest, participant: Participant, trial, errors: dict) -> dict:
    stimulus = trial.stimulus

    def media(kind: str) -> str:
        url = reverse(
            "participate:trial_media",
            kwargs={"token": participant.token, "seq": trial.seq, "kind": kind},
        )
        name = getattr(stimulus, _MEDIA[kind]).name
        key = media_key_make(token=participant.token, seq=trial.seq, kind=kind, name=name)
        return f"{url}?{urlencode({'key': key})}"

    config = {
        "duration": stimulus.duration,
        "muted": trial.muted,
        "played": trial.played_at is not None,
        "audio": media("audio"),
        "video": media("video") if stimulus.video else None,
        "motion": media("motion") if stimulus.playback_motion else None,
        "skeleton": media("skeleton") if stimulus.playback_skeleton else None,
        "played_url": reverse(
            "participate:trial_played", kwargs={"token": participant.token, "seq": trial.seq}
        ),
        "csrf_token": get_token(request),
    }
    questions = trial_questions(trial)
    progress = selectors.participant_progress(participant)
    parts = progress["parts"].get(trial.position, 1)
    return {
        "participant": participant,
        "study": participant.study,
        "trial": trial,
        "parts": parts,
        "questions": [
            {
                "key": q.key,
                "prompt": q.prompt,
                "choices": [
                    {"value": v, "label": (q.anchors[v - 1] if v - 1 < len(q.anchors) else "")}
                    for v in range(1, q.points + 1)
                ],
                "error": errors.get(q.key, ""),
                "chosen": str(request.POST.get(f"q_{q.key}", "")),
            }
            for q in questions
        ],
        "progress": progress,
        "config": config,
    }


@participant_page
@require_http_methods(["GET", "POST"])
def trial(request: HttpRequest, participant: Participant, seq: int) -> HttpResponse:
    if participant.stage != Participant.Stage.TRIALS:
        return _resume(participant)
    errors: dict[str, str] = {}
    message = ""
    status = 200
    if request.method == "POST":
        values = {name[2:]: value for name, value in request.POST.items() if name.startswith("q_")}
        try:
            rated = trial_rate(participant=participant, seq=seq, values=values)
        except Trial.DoesNotExist:
            return _resume(participant)
        except RatingRefused as refused:
            # Shown again with the reason; a clip that is no longer current redirects below.
            errors, message = refused.details if refused.code == "incomplete" else {}, str(refused)
            status = 409 if refused.code in ("not_played", "not_current", "closed") else 400
        else:
            return _resume(rated.participant, seq=rated.next_seq)
    current = participant_current_trial(participant)
    if current is None or current.seq != seq:
        return _resume(participant)
    current = trial_show(trial=current)
    context = _trial_context(request, participant, current, errors)
    context["message"] = message
    return render(request, "studies/trial.html", context, status=status)


@participant_page
@require_POST
def trial_played(request: HttpRequest, participant: Participant, seq: int) -> HttpResponse:
    raw = request.POST.get("play_seconds")
    if raw is None and request.content_type == "application/json":
        try:
            raw = json.loads(request.body or b"{}").get("play_seconds")
        except (ValueError, AttributeError):
            return error_response("invalid", "the body is not a JSON object", 400)
    try:
        play_seconds = float(raw)
    except (TypeError, ValueError):
        return error_response("invalid", "play_seconds must be a number", 400)
    if not math.isfinite(play_seconds) or play_seconds < 0:
        return error_response("invalid", "play_seconds must be a finite number ≥ 0", 400)
    try:
        trial = trial_play_record(participant=participant, seq=seq, play_seconds=play_seconds)
    except Trial.DoesNotExist:
        return error_response("not_found", "no such clip", 404)
    except RatingRefused as refused:
        return domain_error_response(refused)
    return JsonResponse({"played": True, "play_count": trial.play_count})


@never_cache
def trial_media(request: HttpRequest, token: str, seq: int, kind: str) -> HttpResponse:
    if kind not in _MEDIA:
        raise Http404("unknown media")
    name = media_key_read(request.GET.get("key", ""), token=token, seq=seq, kind=kind)
    if name is None:
        return _trial_media_checked(request, token, seq, kind)
    if throttled("participant", token):
        return _too_many(request)
    storage = Stimulus._meta.get_field(_MEDIA[kind]).storage
    try:
        handle = storage.open(name, "rb")
    except FileNotFoundError:
        raise Http404("this clip has no such media") from None
    return ranged_file_response(request, handle, name=name)


@participant_page
def _trial_media_checked(
    request: HttpRequest, participant: Participant, seq: int, kind: str
) -> HttpResponse:
    trial = selectors.participant_trial(participant, seq)
    if trial is None:
        raise Http404("no such clip")
    stored = getattr(trial.stimulus, _MEDIA[kind])
    if not stored:
        raise Http404("this clip has no such media")
    return ranged_file_response(request, stored.open("rb"), name=stored.name)


@participant_page
def done(request: HttpRequest, participant: Participant) -> HttpResponse:
    if participant.stage != Participant.Stage.DONE:
        return _resume(participant)
    finish_url = selectors.participant_finish_url(participant)
    context = {
        "participant": participant,
        "study": participant.study,
        "code": selectors.participant_code(participant),
        "finish_url": finish_url,
        "platform": _platform_name(finish_url),
        # The page (with the code and the button) shows first, then forwards by itself.
        "forward_url": finish_url if participant.status == Participant.Status.COMPLETED else "",
    }
    return render(request, "studies/done.html", context)


def _platform_name(finish_url: str) -> str:
    return "Prolific" if "prolific." in finish_url else "the recruiting platform"
