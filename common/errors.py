"""The one base of the apps' domain errors: a machine code, a sentence for people, details.

`common.api_errors` maps every DomainError to the JSON error envelope (its class's `status`);
pages that show one as HTML catch the subclass they expect.
"""

from __future__ import annotations

from typing import ClassVar


class DomainError(Exception):
    """A request refused by a domain rule (nothing was written)."""

    status: ClassVar[int] = 400

    def __init__(self, code: str, message: str, details: dict | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.details = dict(details or {})
