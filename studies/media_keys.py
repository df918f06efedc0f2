"""Signed keys on a clip page's media URLs, so the clip's files are served without a query.

A clip page asks for three or four files at once (audio, motion, skeleton, video), each of
which would otherwise look up the participant and the trial again: under load these lookups
were a tenth of the server's CPU (session 3 in docs/benchmarks-log.md). The page, which has checked the
participant, puts a key on each URL: the file's storage name, signed with SECRET_KEY for that
token, clip and kind only, and valid for MEDIA_KEY_MAX_AGE. A URL without a valid key (none,
expired, another URL's, altered) is served the checked way. Like the token itself, a keyed URL
is a capability: whoever has it may fetch that one file until the key expires.
"""

from __future__ import annotations

from django.core import signing

MEDIA_KEY_MAX_AGE = 2 * 60 * 60  # seconds; a reload of the clip page gives fresh keys


def _salt(token: str, seq: int, kind: str) -> str:
    return f"studies.media:{token}:{seq}:{kind}"


def media_key_make(*, token: str, seq: int, kind: str, name: str) -> str:
    """Return the key that lets this token's clip `seq` serve the stored file `name` as `kind`."""
    return signing.dumps(name, salt=_salt(token, seq, kind), compress=False)


def media_key_read(key: str, *, token: str, seq: int, kind: str) -> str | None:
    """Return the storage name a key grants for this URL, or None (missing, bad or expired)."""
    if not key:
        return None
    try:
        name = signing.loads(key, salt=_salt(token, seq, kind), max_age=MEDIA_KEY_MAX_AGE)
    except signing.BadSignature:  # includes SignatureExpired
        return None
    return name if isinstance(name, str) and name else None
