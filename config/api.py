"""The project's one JSON API (django-ninja): each app's Router, one error envelope, OpenAPI at /api/docs."""

from ninja import NinjaAPI
from ninja.security import django_auth

from annotator.api import router as annotator_router
from common.api_errors import api_errors_register

api = NinjaAPI(
    title="GestureLab API",
    version="1",
    description="Assignments, take data and a rater's segments. Every error answers "
    '{"error": {"code", "message", "details"}}.',
    auth=django_auth,
    urls_namespace="api",
)
api_errors_register(api)
api.add_router("/", annotator_router)
