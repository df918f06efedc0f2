"""A database that stays locked past its timeout answers 503 + Retry-After, never a 500.

SQLite lets one writer in at a time; a write that waited its whole busy timeout (a long import,
a backup, a stuck process) fails with OperationalError "database is locked". That is the server
being busy, not a bug: the client is told to come back (the annotation tool's autosave retries
with backoff and keeps the edit), and the log gets one warning line instead of a traceback.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable

from django.db import OperationalError
from django.http import HttpRequest, HttpResponse
from django.template.loader import render_to_string
from django.views.defaults import server_error as django_server_error

from common.envelope import error_response

logger = logging.getLogger("gesturelab.busy")

# Seconds a client is asked to wait; the tool's backoff never comes back sooner than this.
RETRY_AFTER_S = 2

# SQLITE_BUSY ("database is locked") and SQLITE_LOCKED ("database table is locked").
_BUSY_MESSAGES = ("database is locked", "database table is locked", "database is busy")


def database_busy(exc: BaseException | None) -> bool:
    """Return True when the exception is the database refusing a lock it could not get in time."""
    return isinstance(exc, OperationalError) and any(m in str(exc).lower() for m in _BUSY_MESSAGES)


def _wants_json(request: HttpRequest) -> bool:
    return (
        request.path.startswith("/api/")
        or "application/json" in request.headers.get("Accept", "")
        or request.content_type == "application/json"
    )


def busy_response(request: HttpRequest) -> HttpResponse:
    """Return the 503 answer to a request the busy database refused (JSON envelope or a page)."""
    logger.warning("database busy: %s %s answered 503", request.method, request.path)
    if _wants_json(request):
        response = error_response(
            "busy",
            "the server is busy; nothing was saved, try again shortly",
            503,
            {"retry_after": RETRY_AFTER_S},
        )
    else:
        html = render_to_string(
            "busy.html", {"retry_after": RETRY_AFTER_S, "was_post": request.method == "POST"}
        )
        response = HttpResponse(html, status=503)
    response["Retry-After"] = str(RETRY_AFTER_S)
    response["Cache-Control"] = "no-store"
    # Logged above as a warning; django.request would log every 5xx as an error.
    response._has_been_logged = True
    return response


class DatabaseBusyMiddleware:
    """Turn a view's "database is locked" into busy_response; other exceptions pass through."""

    def __init__(self, get_response: Callable[[HttpRequest], HttpResponse]) -> None:
        self.get_response = get_response

    def __call__(self, request: HttpRequest) -> HttpResponse:
        return self.get_response(request)

    def process_exception(self, request: HttpRequest, exception: Exception) -> HttpResponse | None:
        return busy_response(request) if database_busy(exception) else None


def server_error(request: HttpRequest, template_name: str = "500.html") -> HttpResponse:
    """Return busy_response for a busy database outside a view (e.g. saving the session), else 500."""
    if database_busy(sys.exc_info()[1]):
        return busy_response(request)
    return django_server_error(request, template_name=template_name)
