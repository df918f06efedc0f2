"""Every refusal of the apps is a DomainError, answered by the one envelope with its status."""

from __future__ import annotations

import json

import pytest
from django.test import Client
from django.urls import reverse

import annotator.services
import studies.services
from common.api_errors import domain_error_response
from common.errors import DomainError


def _subclasses(cls: type) -> set[type]:
    found = set()
    for sub in cls.__subclasses__():
        found |= {sub} | _subclasses(sub)
    return found


def test_the_apps_refusals_are_domain_errors_with_a_status_of_their_own():
    apps_errors = {
        annotator.services.LeaseLost,
        annotator.services.SegmentProblem,
        annotator.services.SegmentConflict,
        annotator.services.AssignmentReadOnly,
        annotator.services.SubmitProblems,
        annotator.services.LabelImportError,
        annotator.services.ExportError,
        studies.services.StudyNotOpen,
        studies.services.DuplicateParticipant,
        studies.services.WrongStage,
        studies.services.RatingRefused,
    }
    assert apps_errors <= _subclasses(DomainError)
    assert {cls.status for cls in apps_errors} <= {400, 403, 409, 422}
    assert annotator.services.LeaseLost.status == 409
    assert annotator.services.SegmentProblem.status == 422


def test_a_domain_error_answers_its_envelope_with_its_status():
    problems = [{"segment": "s1", "problem": "no level chosen"}]
    response = domain_error_response(annotator.services.SubmitProblems(problems))
    assert response.status_code == 422
    assert json.loads(response.content) == {
        "error": {
            "code": "incomplete",
            "message": "1 problem(s) block submitting",
            "details": {"problems": problems},
        }
    }


def test_a_segment_problem_keeps_its_field_in_the_details():
    error = annotator.services.SegmentProblem("bad", field="start", overlaps="x")
    assert (error.code, error.message, error.details) == (
        "validation",
        "bad",
        {"field": "start", "overlaps": "x"},
    )
    assert str(error) == "bad"


@pytest.mark.django_db
def test_the_root_sends_people_to_the_annotation_home():
    response = Client().get("/")
    assert response.status_code == 302
    assert response["Location"] == reverse("annotator:home") == "/annotation/"
