"""The Chromium binary the browser tests and scripts drive comes from the environment."""

from __future__ import annotations

from scripts.devserver import CHROMIUM_DEFAULT, chromium_path


def test_chromium_path_defaults_to_debians_chromium(monkeypatch):
    monkeypatch.delenv("GESTURELAB_CHROMIUM", raising=False)
    assert chromium_path() == CHROMIUM_DEFAULT == "/usr/bin/chromium"


def test_chromium_path_reads_the_variable_at_call_time(monkeypatch):
    monkeypatch.setenv("GESTURELAB_CHROMIUM", "/opt/chromium/chrome")
    assert chromium_path() == "/opt/chromium/chrome"
    monkeypatch.setenv("GESTURELAB_CHROMIUM", "")
    assert chromium_path() == "/usr/bin/chromium"
