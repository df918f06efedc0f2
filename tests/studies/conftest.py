"""Fixtures of the study tests: a labelled semantic project of two 6 s demo takes, small studies."""

from __future__ import annotations

import pytest

from annotator.services.label_import import labels_import
from tests.annotator.factories import make_project
from tests.studies.factories import make_study


@pytest.fixture
def label_project(demo_dir):
    """Return a semantic project of the two demo takes with two raters' submitted labels."""
    project = make_project(demo_dir, slug="labels")
    for rater in ("rater_a", "rater_b"):
        labels_import(project=project, username=rater, directory=demo_dir / "raters" / rater)
    return project


@pytest.fixture
def study(label_project):
    """Return an open study: 2 takes × 2 windows × 3 methods, 3 clips and 2 attention checks each."""
    return make_study(label_project)


@pytest.fixture(autouse=True)
def fresh_throttle():
    """Start every test with empty request counters (they live in the process's cache)."""
    from django.core.cache import cache

    cache.clear()
    yield
    cache.clear()


@pytest.fixture
def clip_page(study):
    """Return (client, participant, trial, path, html, config): a participant's first clip page,
    shown once (so later requests of it are not the first showing)."""
    import json
    import re

    from django.test import Client

    from studies.models import Trial
    from tests.studies.factories import start, to_trials

    client = Client()
    participant = start(client, study)
    to_trials(client, participant)
    path = client.get(f"/s/{participant.token}/", follow=True).redirect_chain[-1][0]
    html = client.get(path).content
    found = re.search(rb'id="trial-config" type="application/json">(.*?)</script>', html, re.S)
    trial = Trial.objects.get(participant=participant, seq=int(path.rstrip("/").split("/")[-1]))
    return client, participant, trial, path, html, json.loads(found.group(1))
