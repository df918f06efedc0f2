"""Login views that stop password guessing: failed attempts per (username, address) and per address.

Counting per username alone would let anyone lock a known account by failing on purpose; OWASP's
credential-stuffing guidance counts per (account, source) pair instead, with a separate, higher
limit per source address that stops one address from trying many accounts.
"""

from __future__ import annotations

import hashlib
from functools import wraps

from django.conf import settings
from django.http import HttpRequest, HttpResponse
from django.shortcuts import render

from common.throttle import client_address, throttle_count, throttle_hit

WINDOW_SECONDS = 15 * 60
# Failed attempts allowed per window; settings.GESTURELAB_LOGIN_THROTTLE overrides them.
DEFAULT_LIMITS = {"username": 10, "address": 50}


def _keys(request: HttpRequest) -> dict[str, str]:
    """Return the counters a failed attempt counts towards: (username, address), and address."""
    username = request.POST.get("username", "")[:150].strip().lower()
    address = client_address(request)
    # A digest: usernames may hold any character, and cache keys (memcached's) may not.
    pair = hashlib.sha256(f"{address}\0{username}".encode()).hexdigest()
    return {"username": pair, "address": address}


def _limits() -> dict[str, int]:
    return {**DEFAULT_LIMITS, **(getattr(settings, "GESTURELAB_LOGIN_THROTTLE", None) or {})}


def login_throttled(view):
    """Return the login view refusing POSTs (429) once a username from this address, or the
    address over any usernames, failed too often.

    A failed attempt is a POST the view answers without redirecting (the form shown again);
    a successful login does not count, so a user who typed the password wrong twice is not
    locked out for the window.
    """

    @wraps(view)
    def wrapper(request: HttpRequest, *args, **kwargs) -> HttpResponse:
        if request.method != "POST":
            return view(request, *args, **kwargs)
        keys, limits = _keys(request), _limits()
        for kind, key in keys.items():
            failures = throttle_count(scope=f"login-{kind}", key=key, window_seconds=WINDOW_SECONDS)
            if failures >= limits[kind]:
                response = render(
                    request,
                    "registration/too_many_attempts.html",
                    {"minutes": WINDOW_SECONDS // 60},
                    status=429,
                )
                response["Retry-After"] = str(WINDOW_SECONDS)
                return response
        response = view(request, *args, **kwargs)
        if response.status_code == 200:
            for kind, key in keys.items():
                throttle_hit(scope=f"login-{kind}", key=key, window_seconds=WINDOW_SECONDS)
        return response

    return wrapper
