"""Every app has the same anatomy, and a view never shares its name with a service or selector."""

import importlib
import inspect
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
APPS = ("annotator", "runs", "studies")


@pytest.mark.parametrize("app", APPS)
def test_each_app_has_models_services_selectors_views_and_tasks(app):
    folder = ROOT / app
    for module in ("models.py", "views.py", "tasks.py", "urls.py", "apps.py"):
        assert (folder / module).is_file(), f"{app}/{module} is missing"
    for package in ("services", "selectors"):
        assert (folder / package / "__init__.py").is_file(), f"{app}/{package}/ is not a package"


@pytest.mark.parametrize("app", APPS)
def test_no_view_is_named_like_a_service_or_selector(app):
    def functions(module) -> set[str]:
        return {
            name
            for name, value in vars(module).items()
            if inspect.isfunction(value) and value.__module__.startswith(module.__name__)
        }

    views = functions(importlib.import_module(f"{app}.views"))
    for layer in ("services", "selectors"):
        package = importlib.import_module(f"{app}.{layer}")
        public = {name for name in vars(package) if not name.startswith("_")}
        clash = views & public
        assert not clash, f"{app}.views and {app}.{layer} both define {sorted(clash)}"
