"""Playwright driving Debian's Chromium (playwright's own browser download is not available)."""

from __future__ import annotations

import os
import shutil

import pytest

from scripts.devserver import CHROMIUM_ARGS, chromium_path


@pytest.fixture(scope="session")
def browser():
    chromium = chromium_path()
    if not shutil.which(chromium):
        pytest.fail(f"{chromium} is missing: run `make test`, which installs Debian's chromium")
    # Playwright's sync API runs an event loop in this thread; Django's ORM calls made
    # by fixtures here are still synchronous.
    os.environ["DJANGO_ALLOW_ASYNC_UNSAFE"] = "true"
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    page = context.new_page()
    yield page
    context.close()
