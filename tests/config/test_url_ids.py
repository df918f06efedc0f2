"""Ids in URLs: any value beyond the database's integer range answers 404, never a 500."""

from __future__ import annotations

import re

import pytest
from django.contrib.auth import get_user_model
from django.urls import URLPattern, URLResolver, get_resolver

from common.converters import MAX_DATABASE_INT, DatabaseIdConverter

pytestmark = pytest.mark.django_db

OUT_OF_RANGE = ("9223372036854775808", "99999999999999999999", "1" + "0" * 40)
SAMPLE = {"slug": "p", "str": "x", "path": "x", "uuid": "6b0c5f0e-8d3c-4d47-9d0e-2b7f3a1c9e55"}


def _id_routes(patterns, prefix=""):
    for pattern in patterns:
        if isinstance(pattern, URLResolver):
            yield from _id_routes(pattern.url_patterns, prefix + str(pattern.pattern))
        elif isinstance(pattern, URLPattern):
            route = prefix + str(pattern.pattern)
            converters = pattern.pattern.converters
            if any(isinstance(c, DatabaseIdConverter) for c in converters.values()):
                yield route


def _path(route: str, big: str) -> str:
    def value(match: re.Match) -> str:
        kind = match.group(1)
        return big if kind == "id" else SAMPLE[kind]

    return "/" + re.sub(r"<(\w+):\w+>", value, route)


ROUTES = sorted(set(_id_routes(get_resolver().url_patterns)))


def test_every_id_in_the_urlconf_uses_the_bounded_converter():
    assert len(ROUTES) >= 15, ROUTES
    plain_int = [
        route
        for route in _all_routes(get_resolver().url_patterns)
        if "<int:" in route and not route.startswith("admin/")
    ]
    assert not plain_int, f"routes with an unbounded <int:…>: {plain_int}"


def _all_routes(patterns, prefix=""):
    for pattern in patterns:
        if isinstance(pattern, URLResolver):
            yield from _all_routes(pattern.url_patterns, prefix + str(pattern.pattern))
        elif isinstance(pattern, URLPattern):
            yield prefix + str(pattern.pattern)


@pytest.mark.parametrize("route", ROUTES)
def test_an_out_of_range_id_answers_404_for_staff(client, route):
    client.force_login(get_user_model().objects.create_user("boss", is_staff=True))
    for big in OUT_OF_RANGE:
        for method in ("get", "post"):
            response = getattr(client, method)(_path(route, big))
            assert response.status_code == 404, (method, _path(route, big), response.status_code)


def test_the_largest_database_id_still_routes():
    converter = DatabaseIdConverter()
    assert converter.to_python(str(MAX_DATABASE_INT)) == MAX_DATABASE_INT
    with pytest.raises(ValueError):
        converter.to_python(str(MAX_DATABASE_INT + 1))
