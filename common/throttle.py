"""Fixed-window request counters kept in Django's cache: participant pages and failed logins.

The counters live in the "default" cache. The built-in local-memory cache counts per server
process; a deployment with several processes or hosts points GESTURELAB_CACHE_URL at Redis so
that every process shares them (docs/DEPLOY.md).
"""

from __future__ import annotations

import time

from django.core.cache import cache
from django.http import HttpRequest


def client_address(request: HttpRequest) -> str:
    """Return the client's address as the server sees it (no proxy header is trusted)."""
    return request.META.get("REMOTE_ADDR", "") or "unknown"


def _counter_name(scope: str, key: str, window_seconds: int) -> str:
    window = int(time.time() // window_seconds)
    return f"throttle:{scope}:{window_seconds}:{key}:{window}"


def throttle_count(*, scope: str, key: str, window_seconds: int = 60) -> int:
    """Return how many hits `key` has in the scope's current window."""
    return int(cache.get(_counter_name(scope, key, window_seconds), 0))


def throttle_hit(*, scope: str, key: str, window_seconds: int = 60) -> int:
    """Return the key's count in the current window after counting one more hit."""
    name = _counter_name(scope, key, window_seconds)
    if cache.add(name, 1, timeout=window_seconds + 30):
        return 1
    try:
        return cache.incr(name)
    except ValueError:
        # The entry expired between add and incr.
        cache.set(name, 1, timeout=window_seconds + 30)
        return 1
