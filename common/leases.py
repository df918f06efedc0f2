"""When a lease (an annotator's assignment, a participant's session) is worth writing again."""

from __future__ import annotations

from datetime import datetime, timedelta

# A lease extended less than this long ago is not written again: a rater autosaves every few
# seconds, and renewing on each write was one UPDATE in ten of the autosave's statements.
LEASE_RENEWAL_STEP = timedelta(minutes=1)


def lease_renewal_due(*, leased_until: datetime | None, minutes: float, now: datetime) -> bool:
    """Return True unless a lease of `minutes` was extended within the last LEASE_RENEWAL_STEP."""
    if leased_until is None:
        return True
    return leased_until < now + timedelta(minutes=minutes) - LEASE_RENEWAL_STEP
