"""Unknown API URLs and methods answer with the JSON envelope; the rest of the site with pages."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.django_db


def test_an_unknown_api_url_is_a_json_404(client):
    response = client.get("/api/no-such-endpoint")
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "not_found"


def test_a_method_an_endpoint_does_not_take_is_a_json_405_that_names_the_allowed_ones(client):
    response = client.delete("/api/projects/some-project/next")
    assert response.status_code == 405
    error = response.json()["error"]
    assert error["code"] == "method_not_allowed" and error["details"]["allowed"] == ["POST"]
    assert response["Allow"] == "POST"


def test_an_api_404_of_the_api_itself_keeps_its_own_message(admin_client):
    response = admin_client.get("/api/assignments/999999")
    assert response.status_code == 404
    assert response.json()["error"] == {
        "code": "not_found",
        "message": "no such assignment",
        "details": {},
    }


def test_pages_outside_the_api_stay_pages(client):
    response = client.get("/no-such-page/")
    assert response.status_code == 404
    assert response["Content-Type"].startswith("text/html")
