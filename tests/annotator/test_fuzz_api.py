"""Property-based fuzzing of the JSON API, endpoint by endpoint, as a rater with an assignment.

The operations come from the published OpenAPI schema, so an endpoint added to an app's api.py (config/api.py)
is fuzzed without editing this file. For each one hypothesis sends hostile path and query values
(huge, negative and non-numeric ids, malformed UUIDs, someone else's ids) and hostile bodies
(wrong types, missing and extra fields, huge strings, NaN/inf/huge numbers, start > end, times
past the take's end, unknown keyword indices, deep nesting, bytes that are not JSON, the wrong
content type, a body over DATA_UPLOAD_MAX_MEMORY_SIZE). Properties: no 5xx; every 4xx answers
the error envelope {"error": {"code", "message", "details"}}; a refused request changes no row.
Run with --hypothesis-show-statistics to see how often each answer came.
"""

from __future__ import annotations

import json
import math
import re
import uuid
from urllib.parse import quote, urlencode

import pytest
from django.db import connection
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from annotator.models import Assignment, Segment
from annotator.services.assignments import assignment_next
from config.api import api
from tests.annotator.factories import make_project, make_rater, put_segment

pytestmark = pytest.mark.django_db

SCHEMA = api.get_openapi_schema()
OPERATIONS = sorted(
    (method.upper(), path)
    for path, item in SCHEMA["paths"].items()
    for method in item
    if method in ("get", "post", "put", "patch", "delete")
)
FUZZ = settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _operation(method: str, path: str) -> dict:
    return SCHEMA["paths"][path][method.lower()]


def _resolve(schema: dict) -> dict:
    ref = schema.get("$ref")
    if ref:
        return SCHEMA["components"]["schemas"][ref.rsplit("/", 1)[1]]
    return schema


def _body_fields(method: str, path: str) -> list[str]:
    body = _operation(method, path).get("requestBody")
    if not body:
        return []
    schema = _resolve(body["content"]["application/json"]["schema"])
    return sorted(schema.get("properties", {}))


def test_every_api_url_is_in_the_schema():
    """The fuzzed operations cover every route of api.urls (the docs pages aside)."""
    docs = {"openapi-json", "openapi-view", "api-root"}
    patterns, _, _ = api.urls
    routed = {
        "/api/" + re.sub(r"<(?:\w+:)?(\w+)>", r"{\1}", str(pattern.pattern))
        for pattern in patterns
        if pattern.name not in docs
    }
    assert routed == {path for _, path in OPERATIONS}
    assert ("PUT", "/api/assignments/{assignment_id}/segments/{segment_id}") in OPERATIONS


# --- the world the requests hit ------------------------------------------------------------


# A small DATA_UPLOAD_MAX_MEMORY_SIZE, so that an oversized body costs little to send.
BODY_LIMIT = 64 * 1024


@pytest.fixture
def world(demo_dir, client, settings):
    """A logged-in rater with an assignment and a segment, and another rater's assignment."""
    settings.DATA_UPLOAD_MAX_MEMORY_SIZE = BODY_LIMIT
    project = make_project(demo_dir, raters_per_take=2)
    rater = make_rater("rater", project)
    other = make_rater("other", project)
    mine = assignment_next(project=project, rater=rater).assignment
    theirs = assignment_next(project=project, rater=other).assignment
    segment = put_segment(mine, rater, start=1.0, end=2.0, level=3, keywords=(0,))
    segment = put_segment(
        mine, rater, start=1.0, end=2.5, level=4, version=1, segment_id=segment.pk
    )
    foreign = put_segment(theirs, other, start=1.0, end=2.0, level=3)
    client.force_login(rater)
    return {
        "client": client,
        "project": project,
        "assignment": mine,
        "other_assignment": theirs,
        "segment": segment,
        "foreign_segment": foreign,
        "n_words": mine.take.words.count(),
    }


def snapshot() -> tuple:
    """Every row a refused request must leave alone: segments, their keywords, assignments."""
    segments = list(
        Segment.objects.order_by("pk").values_list(
            "pk",
            "assignment_id",
            "start",
            "end",
            "related",
            "level",
            "flag",
            "emotion",
            "version",
            "deleted",
            "updated_at",
        )
    )
    keywords = list(
        Segment.keywords.through.objects.order_by("pk").values_list("segment_id", "word_id")
    )
    assignments = list(
        Assignment.objects.order_by("pk").values_list(
            "pk", "rater_id", "status", "leased_until", "active_seconds", "submitted_at"
        )
    )
    return segments, keywords, assignments


# --- hostile values ------------------------------------------------------------------------

HOSTILE_NUMBERS = [
    -1,
    0,
    1,
    -(2**31),
    2**31,
    2**53 + 1,
    2**63,
    -(2**63) - 1,
    2**64,
    10**30,
    10**400,
    1e308,
    -1e308,
    5e-324,
    -0.0,
    math.nan,
    math.inf,
    -math.inf,
    0.5,
    1e6,
]
HOSTILE_STRINGS = [
    "",
    " ",
    "0",
    "1.5",
    "-1",
    "null",
    "true",
    "NaN",
    "Infinity",
    "0x10",
    "1e999",
    "x" * 10_000,
    "\x00",
    "\ud800",
    "🙂" * 50,
    "<script>alert(1)</script>",
    "' OR 1=1 --",
    "../../etc/passwd",
    "%00",
    "habit",
    "need_cut",
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from(HOSTILE_NUMBERS),
    st.sampled_from(HOSTILE_STRINGS),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=40),
)
json_values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner),
    max_leaves=12,
)


def _mostly(real, hostile):
    """The real value five times in six: deep code paths need ids that exist."""
    return st.integers(0, 5).flatmap(lambda k: hostile if k == 5 else real)


def path_value(kind: str, world: dict):
    """A value for one path parameter: usually the real one, else hostile."""
    if kind == "integer":
        hostile = (
            st.sampled_from(HOSTILE_NUMBERS) | st.integers() | st.sampled_from(HOSTILE_STRINGS)
        )
        mine = world["assignment"].pk
        return _mostly(st.sampled_from([mine] * 4 + [world["other_assignment"].pk]), hostile)
    if kind == "uuid":
        segment = str(world["segment"].pk)
        new = st.uuids().map(str)
        real = st.sampled_from([segment, segment, str(world["foreign_segment"].pk)]) | new
        malformed = st.sampled_from(
            [
                segment.upper(),
                segment.replace("-", ""),
                segment[:-1],
                "{" + segment + "}",
                "00000000-0000-0000-0000-000000000000",
                "zzzzzzzz-zzzz-zzzz-zzzz-zzzzzzzzzzzz",
            ]
        )
        return _mostly(real, malformed | st.sampled_from(HOSTILE_STRINGS))
    real = st.just(world["project"].slug)
    return _mostly(real, st.sampled_from(["nope", *HOSTILE_STRINGS]) | st.text(max_size=20))


def _path_kind(param: dict) -> str:
    schema = param["schema"]
    if schema.get("format") == "uuid":
        return "uuid"
    return "integer" if schema.get("type") == "integer" else "string"


def _as_path_segment(value) -> str:
    # "/" would route to another URL (or none); quoting keeps one value in one path segment.
    text = str(value).replace("/", "")
    return quote(text, safe="", errors="surrogatepass") or "_"


@st.composite
def valid_body(draw, world: dict, version: int) -> dict:
    """Every field a body of the API may have, each with a valid value."""
    duration = world["assignment"].take.duration
    start = draw(st.floats(0, duration - 0.01))
    return {
        # The current version of the segment in the URL (0: a new one), sometimes a stale one.
        "base_version": draw(st.sampled_from([version, version, 0, 1, 2])),
        "start": start,
        "end": draw(st.floats(start + 0.002, duration)),
        "related": draw(st.sampled_from([None, True, False])),
        "level": draw(st.integers(0, 10) | st.none()),
        "flag": draw(st.sampled_from(["", "habit", "need_cut"])),
        "emotion": None,
        "keywords": draw(st.lists(st.integers(0, world["n_words"] - 1), max_size=3)),
        "active_seconds": draw(st.floats(0, 3600)),
    }


@st.composite
def segment_like(draw, fields: list[str], world: dict, version: int) -> dict:
    """A valid body for the endpoint's schema, then up to three hostile edits of it."""
    duration = world["assignment"].take.duration
    valid = draw(valid_body(world, version))
    start = valid["start"]
    # Wrong in the way a buggy client is: times reversed or past the take, unknown words, ...
    wrong = {
        "base_version": st.sampled_from([-1, 10**6, 2**63]),
        "start": st.sampled_from([valid["end"] + 1, duration + 1, -0.5, duration * 100]),
        "end": st.sampled_from([start, start - 1, duration + 1, duration * 100, 0.0]),
        "level": st.sampled_from([-1, 11, 3.5, "3"]),
        "flag": st.sampled_from(["HABIT", "none", " habit"]),
        "emotion": st.integers(0, 7),  # a semantic project refuses any emotion
        "keywords": st.sampled_from([[10_000], [-1], [0, 0, 0], list(range(51)), [2**63]]),
        "active_seconds": st.sampled_from([-1, 3601, 1e308]),
    }
    body = {name: valid.get(name) for name in fields}
    for _ in range(draw(st.integers(0, 3))):
        how = draw(st.sampled_from(["drop", "hostile", "wrong", "wrong", "extra"]))
        if how == "extra" or not fields:
            body[draw(st.text(max_size=12))] = draw(json_values)
            continue
        name = draw(st.sampled_from(fields))
        if how == "drop":
            body.pop(name, None)
        elif how == "wrong" and name in wrong:
            body[name] = draw(wrong[name])
        else:
            body[name] = draw(json_values, label=f"hostile {name}")
    return body


def _dumps(value) -> bytes:
    # Python's json writes NaN and Infinity literals (not JSON, but json.loads reads them back).
    return json.dumps(value, allow_nan=True, ensure_ascii=False).encode("utf-8", "surrogatepass")


@st.composite
def request_body(draw, fields: list[str], world: dict, version: int) -> tuple[bytes, str]:
    """(raw body, content type) for one request."""
    kind = draw(st.sampled_from(["shaped"] * 8 + ["json", "nested", "bytes", "huge", "none"]))
    if kind == "shaped":
        raw = _dumps(draw(segment_like(fields, world, version)))
    elif kind == "json":
        raw = _dumps(draw(json_values))
    elif kind == "nested":
        depth = draw(st.sampled_from([100, 1000, 100_000]))
        raw = (
            (b'{"start":' * depth) + b"1" + (b"}" * depth) if draw(st.booleans()) else b"[" * depth
        )
    elif kind == "huge":
        raw = _dumps({**draw(segment_like(fields, world, version)), "pad": "x" * BODY_LIMIT})
    elif kind == "bytes":
        raw = draw(st.sampled_from([b"\xff\xfe\x00", b"not json", b"{", b"{}}", b"\x00" * 8]))
        raw = raw if draw(st.booleans()) else draw(st.binary(max_size=64))
    else:
        raw = b""
    content_type = draw(
        st.sampled_from(
            [
                *["application/json"] * 6,
                "application/json; charset=latin-1",
                "text/plain",
                "application/x-www-form-urlencoded",
                "multipart/form-data; boundary=xyz",
                "",
            ]
        )
    )
    return raw, content_type


def query_string(draw, params: list[dict], version: int) -> str:
    pairs = []
    for param in params:
        if draw(st.integers(0, 5)) == 0:
            continue
        plausible = st.sampled_from([version, version, 0, 1, 2])
        value = draw(plausible | st.sampled_from(HOSTILE_NUMBERS + HOSTILE_STRINGS))
        pairs.append((param["name"], str(value)))
        if draw(st.integers(0, 5)) == 0:
            pairs.append((param["name"], "7"))  # the same parameter twice
    if draw(st.integers(0, 5)) == 0:
        pairs.append(("unexpected", "1"))
    return urlencode(pairs, errors="surrogatepass")


def _current_version(segment_id) -> int:
    """The version of the segment with this id (0 when there is none), for plausible writes."""
    try:
        pk = uuid.UUID(str(segment_id))
    except ValueError:
        return 0
    return Segment.objects.filter(pk=pk).values_list("version", flat=True).first() or 0


def assert_error_envelope(response) -> None:
    """A 4xx body is exactly {"error": {"code": str, "message": str, "details": dict}}."""
    assert response["Content-Type"].startswith("application/json"), response.content[:200]
    body = json.loads(response.content)
    assert set(body) == {"error"}, body
    error = body["error"]
    assert set(error) == {"code", "message", "details"}, body
    assert isinstance(error["code"], str) and error["code"]
    assert isinstance(error["message"], str) and error["message"]
    assert isinstance(error["details"], dict)


# --- the property --------------------------------------------------------------------------


@pytest.mark.parametrize(("method", "path"), OPERATIONS, ids=[f"{m} {p}" for m, p in OPERATIONS])
@FUZZ
@given(data=st.data())
def test_hostile_requests_never_fail_the_server_nor_write_when_refused(world, method, path, data):
    operation = _operation(method, path)
    params = operation.get("parameters", [])
    url, version = path, 0
    for param in (p for p in params if p["in"] == "path"):
        value = data.draw(path_value(_path_kind(param), world), label=param["name"])
        url = url.replace("{" + param["name"] + "}", _as_path_segment(value))
        if _path_kind(param) == "uuid":
            version = _current_version(value)
    query = query_string(data.draw, [p for p in params if p["in"] == "query"], version)
    if query:
        url += "?" + query
    fields = _body_fields(method, path)
    raw, content_type = data.draw(request_body(fields, world, version), label="body")

    before = snapshot()
    client = world["client"]
    response = client.generic(method, url, data=raw, content_type=content_type)

    assert response.status_code < 500, (url, raw[:300], response.content[:500])
    if 400 <= response.status_code < 500:
        assert_error_envelope(response)
        error = response.json()["error"]
        # --hypothesis-show-statistics shows how often each answer came (a check on the mix).
        event(f"HTTP {response.status_code} {error['code']}: {error['message'][:40]}")
        assert snapshot() == before, (url, raw[:300], response.content[:300])
    else:
        event(f"HTTP {response.status_code}")
    assert not connection.needs_rollback


def _typed_fields(method: str, path: str) -> dict[str, str]:
    """The body's number, integer and boolean fields, by JSON type (nullable ones included)."""
    body = _operation(method, path).get("requestBody")
    if not body:
        return {}
    schema = _resolve(body["content"]["application/json"]["schema"])
    typed = {}
    for name, prop in schema.get("properties", {}).items():
        types = {p.get("type") for p in prop.get("anyOf", [prop])} - {"null", None}
        if len(types) == 1 and (kind := types.pop()) in ("number", "integer", "boolean"):
            typed[name] = kind
    return typed


TYPED_OPERATIONS = [(m, p) for m, p in OPERATIONS if _typed_fields(m, p)]


def _mistyped(kind: str, valid):
    """Values a lenient parser would coerce into a valid `kind`: a client bug, not a value."""
    if kind == "boolean":
        return st.sampled_from(["true", "false", 1, 0, "1"])
    as_text = st.just(str(valid)) | st.sampled_from(["3", "5.0", "0"])
    wrong = as_text | st.booleans()
    return wrong | st.just(float(valid)) if kind == "integer" and valid is not None else wrong


@pytest.mark.parametrize(
    ("method", "path"), TYPED_OPERATIONS, ids=[f"{m} {p}" for m, p in TYPED_OPERATIONS]
)
@FUZZ
@given(data=st.data())
def test_a_number_or_flag_of_the_wrong_json_type_is_always_refused(world, method, path, data):
    assert ("PUT", "/api/assignments/{assignment_id}/segments/{segment_id}") in TYPED_OPERATIONS
    url = path.replace("{assignment_id}", str(world["assignment"].pk)).replace(
        "{segment_id}", str(uuid.uuid4())
    )
    typed = _typed_fields(method, path)
    valid = data.draw(valid_body(world, 0), label="valid body")
    body = {name: valid[name] for name in _body_fields(method, path)}

    name = data.draw(st.sampled_from(sorted(typed)), label="field")
    body[name] = data.draw(_mistyped(typed[name], body[name]), label="mistyped")

    before = snapshot()
    response = world["client"].generic(
        method, url, data=_dumps(body), content_type="application/json"
    )

    assert response.status_code == 422, (name, body[name], response.content[:300])
    assert response.json()["error"]["code"] == "validation"
    assert snapshot() == before
