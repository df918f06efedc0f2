"""Per-minute request limits for participant endpoints (counted by common.throttle)."""

from __future__ import annotations

from django.conf import settings

from common.throttle import client_address, throttle_hit

__all__ = ["DEFAULT_LIMITS", "client_address", "throttled"]

# Requests per minute; a lab can raise them (settings.GESTURELAB_STUDY_THROTTLE) for a class
# of participants behind one address.
DEFAULT_LIMITS = {"start": 30, "participant": 240}


def _limit(scope: str) -> int:
    limits = getattr(settings, "GESTURELAB_STUDY_THROTTLE", None) or {}
    return int(limits.get(scope, DEFAULT_LIMITS[scope]))


def throttled(scope: str, key: str) -> bool:
    """Return True when `key` made more than the scope's requests in the current minute."""
    return throttle_hit(scope=f"studies-{scope}", key=key) > _limit(scope)
