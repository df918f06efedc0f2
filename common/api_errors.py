"""The API's error answers, registered in one place: every error is the JSON envelope.

A DomainError answers its class's status with its code, message and details; ninja's validation
and authentication errors, HttpError, Http404 and an oversized body answer their envelopes; a
busy database answers 503 (common.busy). Plain JSON views answer a DomainError through
`domain_error_response`, so both surfaces say the same thing for the same refusal.
"""

from __future__ import annotations

from django.core.exceptions import RequestDataTooBig
from django.db import OperationalError
from django.http import Http404, HttpRequest, HttpResponse, JsonResponse
from ninja import NinjaAPI
from ninja.errors import AuthenticationError, HttpError
from ninja.errors import ValidationError as NinjaValidationError

from common.busy import busy_response, database_busy
from common.envelope import error_body, error_response
from common.errors import DomainError


def domain_error_response(error: DomainError) -> JsonResponse:
    """Return the envelope of a domain error as a JSON response with the error's status."""
    return error_response(error.code, error.message, error.status, error.details)


def api_errors_register(api: NinjaAPI) -> None:
    """Register the envelope's exception handlers on the project's NinjaAPI."""

    def answer(request: HttpRequest, status: int, code: str, message: str, details=None):
        return api.create_response(request, error_body(code, message, details), status=status)

    def on_domain_error(request: HttpRequest, exc: DomainError) -> HttpResponse:
        return answer(request, exc.status, exc.code, exc.message, exc.details)

    def on_validation(request: HttpRequest, exc: NinjaValidationError) -> HttpResponse:
        return answer(
            request, 422, "validation", "the request is not valid", {"errors": exc.errors}
        )

    def on_auth(request: HttpRequest, exc: AuthenticationError) -> HttpResponse:
        return answer(request, 401, "not_authenticated", "log in first")

    def on_http(request: HttpRequest, exc: HttpError) -> HttpResponse:
        code = {403: "forbidden", 404: "not_found"}.get(exc.status_code, "error")
        return answer(request, exc.status_code, code, str(exc))

    def on_too_big(request: HttpRequest, exc: RequestDataTooBig) -> HttpResponse:
        # Django would answer its HTML 400 page for a body over DATA_UPLOAD_MAX_MEMORY_SIZE.
        return answer(request, 413, "too_large", "the request body is too large")

    def on_404(request: HttpRequest, exc: Http404) -> HttpResponse:
        return answer(request, 404, "not_found", str(exc) or "not found")

    def on_database_error(request: HttpRequest, exc: OperationalError) -> HttpResponse:
        # ninja would answer a traceback in DEBUG; a busy database is a 503 in every mode.
        if database_busy(exc):
            return busy_response(request)
        raise exc

    api.add_exception_handler(DomainError, on_domain_error)
    api.add_exception_handler(NinjaValidationError, on_validation)
    api.add_exception_handler(AuthenticationError, on_auth)
    api.add_exception_handler(HttpError, on_http)
    api.add_exception_handler(RequestDataTooBig, on_too_big)
    api.add_exception_handler(Http404, on_404)
    api.add_exception_handler(OperationalError, on_database_error)
