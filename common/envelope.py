"""The one JSON error envelope of the API and the participant endpoints.

Every JSON error answers `{"error": {"code", "message", "details"}}` (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from collections.abc import Callable

from django.http import HttpRequest, HttpResponse, JsonResponse


def error_body(code: str, message: str, details: dict | None = None) -> dict:
    """Return the envelope of an error: a machine code, a sentence for people, details."""
    return {"error": {"code": code, "message": message, "details": details or {}}}


def error_response(
    code: str, message: str, status: int, details: dict | None = None
) -> JsonResponse:
    """Return the error's envelope as a JSON response with the given status.

    NaN and Infinity are not JSON: a detail holding one raises here (a bug to fix where the
    value came from) rather than reaching a client as a body its parser rejects.
    """
    return JsonResponse(
        error_body(code, message, details), status=status, json_dumps_params={"allow_nan": False}
    )


# What the URL resolver and django-ninja answer as plain pages under /api/.
_PLAIN_ERRORS = {
    404: ("not_found", "no such API endpoint"),
    405: ("method_not_allowed", "this endpoint does not take that method"),
}


class ApiEnvelopeMiddleware:
    """Answer an unknown API URL (404) or method (405) with the envelope, not an HTML page."""

    def __init__(self, get_response: Callable[[HttpRequest], HttpResponse]) -> None:
        self.get_response = get_response

    def __call__(self, request: HttpRequest) -> HttpResponse:
        response = self.get_response(request)
        if (
            response.status_code in _PLAIN_ERRORS
            and request.path_info.startswith("/api/")
            and not response.get("Content-Type", "").startswith("application/json")
        ):
            code, message = _PLAIN_ERRORS[response.status_code]
            allowed = [m.strip() for m in response.get("Allow", "").split(",") if m.strip()]
            details = {"allowed": allowed} if allowed else {}
            enveloped = error_response(code, message, response.status_code, details)
            if allowed:
                enveloped["Allow"] = response["Allow"]
            return enveloped
        return response
