"""Handing out takes: next take, leases, quota, submission, staff actions on assignments."""

from __future__ import annotations

from dataclasses import dataclass

from django.db import transaction
from django.db.models import Count, Q
from django.utils import timezone

from annotator.models import (
    AnnotationProject,
    Assignment,
    ProjectTake,
    Qualification,
)
from annotator.services.leases import (
    LeaseLost,
    assignment_lease_check,
    lease_grant,
    slot_holders,
    slots_taken,
)
from annotator.services.segments import AssignmentReadOnly, assignment_problems
from common.errors import DomainError

# How many candidate takes one "next take" call tries to lock before giving up.
_CANDIDATES_TRIED = 50


class SubmitProblems(DomainError):
    """A submit refused: `problems` lists what is missing."""

    status = 422

    def __init__(self, problems: list[dict]) -> None:
        message = f"{len(problems)} problem(s) block submitting"
        super().__init__("incomplete", message, {"problems": problems})
        self.problems = problems


@dataclass(frozen=True)
class NextTake:
    assignment: Assignment | None
    state: str  # assigned | quota_done | no_work | failed_qualification
    completion_code: str | None = None


def _gold_takes(project: AnnotationProject):
    return ProjectTake.objects.filter(
        project=project, gold_assignment__isnull=False
    ).select_related("take")


def assignment_next(*, project: AnnotationProject, rater) -> NextTake:
    """Return the take a rater should annotate next in a project (resumed, qualification or new)."""
    from annotator.services.qualification import qualification_evaluate

    now = timezone.now()
    with transaction.atomic():
        current = (
            Assignment.objects.select_for_update(of=("self",))
            .select_related("project", "take")
            .filter(
                project=project,
                rater=rater,
                status=Assignment.Status.ACTIVE,
                purpose__in=[Assignment.Purpose.WORK, Assignment.Purpose.QUALIFICATION],
            )
            .order_by("started_at")
            .first()
        )
        if current is not None:
            try:
                assignment_lease_check(assignment=current)
            except LeaseLost:
                current.status = Assignment.Status.RELEASED
                current.save(update_fields=["status", "updated_at"])
            else:
                return NextTake(lease_grant(assignment=current, now=now), "assigned")

        gold = list(_gold_takes(project))
        if gold:
            qualification, _ = Qualification.objects.get_or_create(project=project, rater=rater)
            if qualification.status == Qualification.Status.PENDING:
                done = set(
                    Assignment.objects.filter(
                        project=project,
                        rater=rater,
                        purpose=Assignment.Purpose.QUALIFICATION,
                        status=Assignment.Status.SUBMITTED,
                    ).values_list("take_id", flat=True)
                )
                pending = [pt for pt in gold if pt.take_id not in done]
                if pending:
                    assignment, _ = Assignment.objects.get_or_create(
                        project=project,
                        take=pending[0].take,
                        rater=rater,
                        defaults={"purpose": Assignment.Purpose.QUALIFICATION},
                    )
                    return NextTake(lease_grant(assignment=assignment, now=now), "assigned")
                qualification = qualification_evaluate(project=project, rater=rater)
            if qualification.status == Qualification.Status.FAILED:
                return NextTake(None, "failed_qualification")

        worked = Assignment.objects.filter(
            project=project, rater=rater, purpose=Assignment.Purpose.WORK
        ).exclude(status=Assignment.Status.RELEASED)
        if worked.count() >= project.quota:
            return NextTake(None, "quota_done", project.completion_code)

        claimed = _claim_free_slot(project=project, rater=rater, now=now)
        if claimed is None:
            state = "quota_done" if worked.exists() else "no_work"
            code = project.completion_code if worked.exists() else None
            return NextTake(None, state, code)
        return NextTake(claimed, "assigned")


def _claim_free_slot(*, project: AnnotationProject, rater, now) -> Assignment | None:
    submitted_by_rater = Assignment.objects.filter(
        project=project, rater=rater, status=Assignment.Status.SUBMITTED
    ).values("take_id")
    candidates = (
        ProjectTake.objects.filter(project=project, gold_assignment__isnull=True)
        .exclude(take_id__in=submitted_by_rater)
        .annotate(
            taken=Count(
                "take__assignments",
                filter=slot_holders(now, prefix="take__assignments__")
                & Q(take__assignments__project=project),
            )
        )
        .filter(taken__lt=project.raters_per_take)
        .order_by("taken", "take__stem")
        .values_list("pk", flat=True)[:_CANDIDATES_TRIED]
    )
    for project_take_id in list(candidates):
        # PostgreSQL: a row another rater is claiming is skipped, not waited for.
        # SQLite: the IMMEDIATE transaction already serialises every writer.
        locked = (
            ProjectTake.objects.select_for_update(skip_locked=True)
            .filter(pk=project_take_id)
            .first()
        )
        if locked is None:
            continue
        held = slots_taken(project_id=project.pk, take_id=locked.take_id, now=now)
        if held >= project.raters_per_take:
            continue
        assignment, _ = Assignment.objects.select_related("project", "take").get_or_create(
            project=project, take_id=locked.take_id, rater=rater
        )
        return lease_grant(assignment=assignment, now=now)
    return None


def assignment_submit(*, assignment: Assignment, user) -> Assignment:
    """Return the assignment submitted; raise SubmitProblems listing what is missing."""
    from annotator.services.qualification import qualification_evaluate

    with transaction.atomic():
        assignment = (
            Assignment.objects.select_for_update(of=("self",))
            .select_related("project", "take")
            .get(pk=assignment.pk)
        )
        if assignment.rater_id != user.pk:
            raise AssignmentReadOnly("only the rater of an assignment may submit it")
        if assignment.status == Assignment.Status.SUBMITTED:
            return assignment
        assignment_lease_check(assignment=assignment)
        problems = assignment_problems(assignment)
        if problems:
            raise SubmitProblems(problems)
        assignment.status = Assignment.Status.SUBMITTED
        assignment.submitted_at = timezone.now()
        assignment.save(update_fields=["status", "submitted_at", "updated_at"])
        if assignment.purpose == Assignment.Purpose.QUALIFICATION:
            gold_ids = set(_gold_takes(assignment.project).values_list("take_id", flat=True))
            done = set(
                Assignment.objects.filter(
                    project=assignment.project,
                    rater=user,
                    purpose=Assignment.Purpose.QUALIFICATION,
                    status=Assignment.Status.SUBMITTED,
                ).values_list("take_id", flat=True)
            )
            if gold_ids <= done:
                qualification_evaluate(project=assignment.project, rater=user)
        return assignment


def assignment_release(*, assignment: Assignment) -> Assignment:
    """Return the assignment released: its slot goes back to the pool, its segments stay."""
    Assignment.objects.filter(pk=assignment.pk).update(
        status=Assignment.Status.RELEASED, leased_until=None, updated_at=timezone.now()
    )
    assignment.refresh_from_db()
    return assignment


def assignment_reopen(*, assignment: Assignment) -> Assignment:
    """Return a submitted assignment made editable again for its rater (leased from now)."""
    with transaction.atomic():
        assignment = (
            Assignment.objects.select_for_update(of=("self",))
            .select_related("project")
            .get(pk=assignment.pk)
        )
        assignment.submitted_at = None
        assignment.save(update_fields=["submitted_at", "updated_at"])
        return lease_grant(assignment=assignment)


def assignment_reassign(*, assignment: Assignment, rater) -> Assignment:
    """Return a new active assignment of the same take for another rater; the old one is released."""
    with transaction.atomic():
        assignment_release(assignment=assignment)
        new, _ = Assignment.objects.select_related("project").get_or_create(
            project=assignment.project, take=assignment.take, rater=rater
        )
        assignment.project.annotators.add(rater)
        return lease_grant(assignment=new)


def assignment_gold_start(*, project: AnnotationProject, take, user) -> Assignment:
    """Return the staff member's reference annotation of a take (created when missing)."""
    with transaction.atomic():
        assignment, _ = Assignment.objects.select_related("project").get_or_create(
            project=project, take=take, rater=user, defaults={"purpose": Assignment.Purpose.GOLD}
        )
        return lease_grant(assignment=assignment)


def project_take_gold_set(*, assignment: Assignment) -> ProjectTake:
    """Return the project take with this submitted staff annotation as its gold reference."""
    with transaction.atomic():
        assignment = Assignment.objects.select_for_update().get(pk=assignment.pk)
        if assignment.status != Assignment.Status.SUBMITTED:
            raise AssignmentReadOnly("only a submitted annotation can be gold")
        project_take = ProjectTake.objects.select_for_update().get(
            project_id=assignment.project_id, take_id=assignment.take_id
        )
        project_take.gold_assignment = assignment
        project_take.save(update_fields=["gold_assignment"])
        Assignment.objects.filter(pk=assignment.pk).update(purpose=Assignment.Purpose.GOLD)
        return project_take
