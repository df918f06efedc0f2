"""Fixtures shared by the annotation tests."""

from __future__ import annotations

import pytest

from annotator.services.assignments import assignment_next
from tests.annotator.factories import make_project, make_rater


@pytest.fixture
def working_rater(demo_dir, client):
    """Return (project, rater, assignment, client): a rater logged in with a take handed out."""
    project = make_project(demo_dir, raters_per_take=2)
    rater = make_rater("rater", project)
    client.force_login(rater)
    assignment = assignment_next(project=project, rater=rater).assignment
    return project, rater, assignment, client
