from django.apps import AppConfig


class CommonConfig(AppConfig):
    """What several apps share: worker liveness and recovery, the JSON error envelope, the
    busy-database answer, throttles, HTTP ranges, login throttling, spreadsheet cells."""

    name = "common"
    verbose_name = "Shared infrastructure"
