"""The error pages people meet: participants never see a developer page, even with debug on.

With ``DJANGO_DEBUG`` on (``make run``) Django answers a 404 or 500 with its technical pages (the
URL list, a traceback with settings). A lab may point a pilot study at such a server, so on the
participants' URLs (``/s/<token>/…`` and a study's start link) the middleware answers with the
study's plain page instead. A failed CSRF check (a cookie lost or out of date) shows a page that
lets the person go on rather than Django's explanation for developers.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable

from django.conf import settings
from django.http import Http404, HttpRequest, HttpResponse
from django.shortcuts import render

logger = logging.getLogger("django.request")

_PARTICIPANT_PATH = re.compile(r"^/(?:s/(?P<token>[^/]+)/|studies/[^/]+/start/)")


def debug_mode(request: HttpRequest) -> dict:
    """Return the template context's ``debug_mode``: whether the server runs with debug on."""
    return {"debug_mode": settings.DEBUG}


def _participant_page(request: HttpRequest, title: str, message: str, status: int) -> HttpResponse:
    found = _PARTICIPANT_PATH.match(request.path_info)
    token = found.group("token") if found else None
    context = {"title": title, "message": message, "resume_token": token}
    return render(request, "studies/participant_message.html", context, status=status)


def _not_found(request: HttpRequest) -> HttpResponse:
    return _participant_page(
        request, "Page not found", "This page does not exist. Please use the study's link.", 404
    )


class ParticipantErrorPagesMiddleware:
    """Answer 404s and server errors on participants' URLs with a plain page, debug or not."""

    def __init__(self, get_response: Callable[[HttpRequest], HttpResponse]) -> None:
        self.get_response = get_response

    def __call__(self, request: HttpRequest) -> HttpResponse:
        response = self.get_response(request)
        if (
            settings.DEBUG
            and response.status_code == 404
            and getattr(request, "resolver_match", None) is None
            and _PARTICIPANT_PATH.match(request.path_info)
        ):
            return _not_found(request)  # no URL matched: the debug page lists every URL
        return response

    def process_exception(self, request: HttpRequest, exception: Exception) -> HttpResponse | None:
        if not settings.DEBUG or not _PARTICIPANT_PATH.match(request.path_info):
            return None  # without debug, Django's own handlers already answer plainly
        if isinstance(exception, Http404):
            return _not_found(request)
        logger.error("Server error on %s", request.path, exc_info=exception)
        return _participant_page(
            request,
            "Something went wrong",
            "The study could not show this page. Please try again in a minute; your answers so "
            "far are saved.",
            500,
        )


def csrf_failure(request: HttpRequest, reason: str = "") -> HttpResponse:
    """Return a page for a form whose security cookie was lost: a way on, not a developer page."""
    if _PARTICIPANT_PATH.match(request.path_info):
        return _participant_page(
            request,
            "This page has expired",
            "Your browser did not send this page's security cookie (it may have been cleared, "
            "or the page was open for a long time). Nothing was lost: continue where you were.",
            403,
        )
    return render(request, "csrf_failure.html", {"path": request.path}, status=403)
