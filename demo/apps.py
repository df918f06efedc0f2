from django.apps import AppConfig


class DemoConfig(AppConfig):
    """Demo seeding: sits above every app it seeds (annotator, runs, studies)."""

    name = "demo"
    verbose_name = "Demo data"
