"""Fixtures shared by the whole suite: small synthesised BEAT takes, parsed once per process."""

from __future__ import annotations

import copy
import dataclasses
import os
import shutil
import sys
import warnings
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


@pytest.fixture(scope="session", autouse=True)
def takes_prepared_once():
    """Parse each distinct take once per test process (per xdist worker), not once per test.

    Most tests import the same demo takes, and parsing them (BVH, forward kinematics, the
    playback data and waveform peaks) is most of a test's set-up. The import services call
    take_prepare with the files' hashes, so a take whose files hash alike is the same take:
    its prepared data is kept and handed out again, a deep copy naming the caller's files.
    Everything after the parse (rows, stored files, links) is written by each test, inside its
    own transaction, as before; a changed file is a new key, so it is parsed (and checked).
    """
    import annotator.services  # noqa: F401 (what imports take_prepare is loaded)
    from annotator.take_sources import take_prepare, take_source_hashes

    prepared: dict[tuple, object] = {}

    def take_prepare_once(source, *, hashes=None):
        hashes = hashes or take_source_hashes(source)
        key = (source.stem, hashes[0], tuple(sorted(hashes[1].items())))
        if key not in prepared:
            prepared[key] = dataclasses.replace(take_prepare(source, hashes=hashes), source=None)
        return dataclasses.replace(copy.deepcopy(prepared[key]), source=source)

    # The services import the function by name: replace it wherever it was imported.
    patch = pytest.MonkeyPatch()
    importers = [
        module
        for name, module in list(sys.modules.items())
        if name.startswith("annotator.")
        and name != "annotator.take_sources"
        and getattr(module, "take_prepare", None) is take_prepare
    ]
    for module in importers:
        patch.setattr(module, "take_prepare", take_prepare_once)
    if not importers:
        warnings.warn("no module imports take_prepare: each test parses its takes", stacklevel=1)
    yield
    patch.undo()
