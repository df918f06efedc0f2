"""Crowd onboarding: join links (Prolific / MTurk ids) and staff invitations in bulk."""

from __future__ import annotations

import csv
import hashlib
import io
import re
import secrets
import string
from typing import cast

from django.contrib.auth import get_user_model
from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction

from annotator.models import AnnotationProject, RaterProfile

_SAFE = re.compile(r"[^A-Za-z0-9_.@+-]")
_USERNAME_MAX = 150
_EXTERNAL_ID_MAX = cast(int, RaterProfile._meta.get_field("external_id").max_length)


# Letters and digits only: a password starting with "-" or "=" would leave the CSV download
# with a leading quote (the formula-injection rule) that raters would type in too.
_PASSWORD_ALPHABET = string.ascii_letters + string.digits


def _password_new(length: int = 14) -> str:
    """Return a random password of letters and digits (about 83 bits at 14 characters)."""
    return "".join(secrets.choice(_PASSWORD_ALPHABET) for _ in range(length))


def _username_for(source: str, external_id: str) -> str:
    """Return a free username for a joining rater: readable, and never another worker's.

    The external id itself is stored exactly (RaterProfile.external_id, unique per source) and is
    what identifies the worker; the username only has to be unique. A plain ``source-id`` is used
    when the id is made of safe characters, fits and is free; otherwise the cleaned, shortened id
    gets a digest of the exact id, so ``x!`` and ``x?`` (or two long ids sharing a prefix) never
    become the same account name.
    """
    user_model = get_user_model()
    if not external_id:
        return f"rater-{secrets.token_hex(4)}"
    cleaned = _SAFE.sub("", external_id)
    plain = f"{source}-{cleaned}"
    if (
        cleaned == external_id
        and len(plain) <= _USERNAME_MAX
        and not user_model.objects.filter(username=plain).exists()
    ):
        return plain
    digest = hashlib.sha256(f"{source}\0{external_id}".encode()).hexdigest()[:10]
    head = f"{source}-{cleaned}"[: _USERNAME_MAX - len(digest) - 1]
    candidate = f"{head}-{digest}"
    while user_model.objects.filter(username=candidate).exists():
        candidate = f"{head[: _USERNAME_MAX - len(digest) - 10]}-{digest}-{secrets.token_hex(4)}"
    return candidate


def _profile_for(source: str, external_id: str) -> RaterProfile | None:
    return (
        RaterProfile.objects.select_related("user")
        .filter(source=source, external_id=external_id)
        .first()
    )


def rater_join(*, project: AnnotationProject, source: str, external_id: str = ""):
    """Return the rater account for a join-link visit (created on the first visit)."""
    if len(external_id) > _EXTERNAL_ID_MAX:
        raise ValidationError(
            f"the participant id is {len(external_id)} characters long; "
            f"at most {_EXTERNAL_ID_MAX} are accepted"
        )
    if any(not ch.isprintable() for ch in external_id):
        raise ValidationError("the participant id holds control characters")
    try:
        return _join_once(project=project, source=source, external_id=external_id)
    except IntegrityError:
        # Another first visit (a second tab, a double click) created the worker's account, or
        # took the username, between the look-up and the insert: the second look finds it.
        return _join_once(project=project, source=source, external_id=external_id)


@transaction.atomic
def _join_once(*, project: AnnotationProject, source: str, external_id: str):
    profile = _profile_for(source, external_id) if external_id else None
    if profile is None:
        user = get_user_model().objects.create_user(username=_username_for(source, external_id))
        user.set_unusable_password()
        user.save(update_fields=["password"])
        profile = RaterProfile.objects.create(user=user, source=source, external_id=external_id)
    project.annotators.add(profile.user)
    return profile.user


def raters_invite(*, project: AnnotationProject, csv_text: str) -> list[tuple[str, str]]:
    """Return (username, password) for each new rater invited from CSV text, all or none."""
    rows = [row for row in csv.reader(io.StringIO(csv_text)) if row and row[0].strip()]
    if rows and rows[0][0].strip().lower() == "username":
        rows = rows[1:]
    if not rows:
        raise ValidationError("the list holds no usernames")
    user_model = get_user_model()
    created = []
    with transaction.atomic():
        for line, row in enumerate(rows, start=1):
            username = row[0].strip()
            email = row[1].strip() if len(row) > 1 else ""
            if _SAFE.search(username) or len(username) > _USERNAME_MAX:
                raise ValidationError(f"line {line}: {username!r} is not a valid username")
            if user_model.objects.filter(username=username).exists():
                user = user_model.objects.get(username=username)
                project.annotators.add(user)
                continue
            password = _password_new()
            user = user_model.objects.create_user(username=username, email=email, password=password)
            RaterProfile.objects.create(user=user, source=RaterProfile.Source.INVITE)
            project.annotators.add(user)
            created.append((username, password))
    return created
