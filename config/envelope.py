"""The one JSON error envelope of the API and the participant endpoints.

Every JSON error answers `{"error": {"code", "message", "details"}}` (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from django.http import JsonResponse


def error_body(code: str, message: str, details: dict | None = None) -> dict:
    """Return the envelope of an error: a machine code, a sentence for people, details."""
    return {"error": {"code": code, "message": message, "details": details or {}}}


def error_response(
    code: str, message: str, status: int, details: dict | None = None
) -> JsonResponse:
    """Return the error's envelope as a JSON response with the given status."""
    return JsonResponse(error_body(code, message, details), status=status)
