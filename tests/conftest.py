"""Fixtures shared by the whole suite: small synthesised BEAT takes."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import settings as hypothesis_settings

from core_model.demo import make_demo_data

# "ci" (the default): few examples, a fixed seed so that a red run replays the same inputs, no
# per-example deadline (shared CI machines stall). HYPOTHESIS_PROFILE=thorough for a long hunt.
hypothesis_settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
hypothesis_settings.register_profile("thorough", max_examples=5000, deadline=None)
hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def demo_source(tmp_path_factory) -> Path:
    """Return a read-only folder of two short synthesised BEAT takes (do not modify)."""
    folder = tmp_path_factory.mktemp("demo-source")
    make_demo_data(folder, takes=2, seconds=6.0, seed=7)
    return folder


@pytest.fixture
def demo_dir(demo_source, tmp_path) -> Path:
    """Return a private copy of the demo takes that a test may change."""
    target = tmp_path / "takes"
    shutil.copytree(demo_source, target)
    return target


@pytest.fixture(autouse=True)
def isolated_storage(settings, tmp_path) -> None:
    """Give every test its own media folder and var folder (uploads, demo credentials)."""
    settings.MEDIA_ROOT = tmp_path / "media"
    settings.VAR_DIR = tmp_path / "var"
