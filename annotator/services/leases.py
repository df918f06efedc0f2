"""Leases on started assignments: a rater slot is held while the lease runs, then freed."""

from __future__ import annotations

from datetime import datetime, timedelta

from django.db.models import Q
from django.utils import timezone

from annotator.models import Assignment
from common.errors import DomainError
from common.leases import lease_renewal_due


class LeaseLost(DomainError):
    """The lease expired and the take was handed to enough other raters meanwhile."""

    status = 409

    def __init__(self, message: str) -> None:
        super().__init__("lease_lost", message)


def slot_holders(now: datetime, *, prefix: str = "") -> Q:
    """Return a filter for work assignments that hold a rater slot at `now`."""
    return Q(**{f"{prefix}purpose": Assignment.Purpose.WORK}) & (
        Q(**{f"{prefix}status": Assignment.Status.SUBMITTED})
        | Q(**{f"{prefix}status": Assignment.Status.ACTIVE, f"{prefix}leased_until__gt": now})
    )


def slots_taken(
    *, project_id: int, take_id: int, now: datetime, excluding: Assignment | None = None
) -> int:
    """Return how many rater slots of a take are held at `now`."""
    holders = Assignment.objects.filter(project_id=project_id, take_id=take_id).filter(
        slot_holders(now)
    )
    if excluding is not None:
        holders = holders.exclude(pk=excluding.pk)
    return holders.count()


def lease_grant(*, assignment: Assignment, now: datetime | None = None) -> Assignment:
    """Return the assignment active and leased for the project's lease time from now."""
    now = now or timezone.now()
    assignment.status = Assignment.Status.ACTIVE
    assignment.leased_until = now + timedelta(minutes=assignment.project.lease_minutes)
    assignment.save(update_fields=["status", "leased_until", "updated_at"])
    return assignment


def assignment_lease_check(*, assignment: Assignment) -> None:
    """Raise LeaseLost if an expired work assignment's take has been filled by other raters."""
    if assignment.purpose != Assignment.Purpose.WORK:
        return
    now = timezone.now()
    expired = assignment.status == Assignment.Status.RELEASED or (
        assignment.leased_until is not None and assignment.leased_until <= now
    )
    if not expired:
        return
    held = slots_taken(
        project_id=assignment.project_id, take_id=assignment.take_id, now=now, excluding=assignment
    )
    if held >= assignment.project.raters_per_take:
        raise LeaseLost(
            "this take was handed to other raters after your lease expired; "
            "your segments are kept — ask the project's researcher to reassign it"
        )


def assignment_lease_renew(*, assignment: Assignment, active_seconds: float = 0.0) -> Assignment:
    """Return the assignment with its lease extended from now (and time spent added).

    Within a minute of the last extension nothing is written unless time is to be added.
    """
    assignment_lease_check(assignment=assignment)
    now = timezone.now()
    if (
        active_seconds <= 0
        and assignment.status == Assignment.Status.ACTIVE
        and not lease_renewal_due(
            leased_until=assignment.leased_until,
            minutes=assignment.project.lease_minutes,
            now=now,
        )
    ):
        return assignment
    assignment.active_seconds += max(0.0, active_seconds)
    assignment.status = Assignment.Status.ACTIVE
    assignment.leased_until = now + timedelta(minutes=assignment.project.lease_minutes)
    assignment.save(update_fields=["active_seconds", "status", "leased_until", "updated_at"])
    return assignment
