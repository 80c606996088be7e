"""CORS is an explicit allow-list (HYDM_CORS_ORIGINS), off by default (app/main.py middleware_stack)."""

import json

import pytest
from conftest import JOINTS_DEG, ROBOT, assert_problem
from fastapi.testclient import TestClient

from app.core.config import Settings
from app.main import create_app

ALLOWED = "https://ops.depot.example"
OTHER = "https://evil.example"


def preflight(client, origin, method="PUT", headers="authorization, x-api-key, content-type, x-request-id"):
    return client.options(
        "/v1/poses/1",
        headers={"origin": origin, "access-control-request-method": method, "access-control-request-headers": headers},
    )


@pytest.fixture
def cors(tmp_path):
    settings = Settings(data_dir=tmp_path, cors_origins=[ALLOWED], max_body_bytes=4096)
    with TestClient(create_app(settings, robot=ROBOT), raise_server_exceptions=False) as c:
        yield c


@pytest.mark.parametrize("method", ["GET", "POST", "PUT", "DELETE"])
def test_a_preflight_from_an_allowed_origin_allows_every_method_and_header_the_api_uses(cors, method):
    response = preflight(cors, ALLOWED, method)
    assert response.status_code == 200
    assert response.headers["access-control-allow-origin"] == ALLOWED
    assert method in response.headers["access-control-allow-methods"]
    allowed = {h.strip().lower() for h in response.headers["access-control-allow-headers"].split(",")}
    assert {"authorization", "x-api-key", "content-type", "x-request-id"} <= allowed
    assert "access-control-allow-credentials" not in response.headers  # keys travel in headers, no cookies


def test_a_simple_request_from_an_allowed_origin_may_read_the_answer_and_its_request_id(cors):
    response = cors.post("/v1/fk", json={"joints_deg": JOINTS_DEG}, headers={"origin": ALLOWED})
    assert response.status_code == 200
    assert response.headers["access-control-allow-origin"] == ALLOWED
    assert "x-request-id" in response.headers["access-control-expose-headers"].lower()


def test_error_answers_carry_cors_headers_too_so_a_browser_can_read_them(cors):
    big = json.dumps({"joints_deg": JOINTS_DEG}) + " " * 8192
    response = cors.post("/v1/fk", content=big, headers={"origin": ALLOWED, "content-type": "application/json"})
    assert_problem(response, 413)
    assert response.headers["access-control-allow-origin"] == ALLOWED
    assert cors.get("/v1/nope", headers={"origin": ALLOWED}).headers["access-control-allow-origin"] == ALLOWED


def test_a_disallowed_origin_gets_no_cors_grant(cors):
    response = preflight(cors, OTHER)
    assert response.status_code == 400
    assert "access-control-allow-origin" not in response.headers
    response = cors.post("/v1/fk", json={"joints_deg": JOINTS_DEG}, headers={"origin": OTHER})
    assert response.status_code == 200  # the server answers; the browser withholds it from the page
    assert "access-control-allow-origin" not in response.headers


def test_an_unlisted_method_or_header_is_refused_in_the_preflight(cors):
    assert preflight(cors, ALLOWED, "PATCH").status_code == 400
    assert preflight(cors, ALLOWED, "GET", headers="x-secret-header").status_code == 400


def test_without_configured_origins_there_is_no_cors_at_all(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path), robot=ROBOT)) as c:
        response = preflight(c, ALLOWED)
        assert response.status_code == 405  # no CORS middleware: OPTIONS is just an unknown method
        assert not any(h.startswith("access-control-") for h in response.headers)
        response = c.post("/v1/fk", json={"joints_deg": JOINTS_DEG}, headers={"origin": ALLOWED})
        assert response.status_code == 200
        assert not any(h.startswith("access-control-") for h in response.headers)


def test_origins_come_from_the_environment_as_a_comma_separated_list(monkeypatch):
    monkeypatch.setenv("HYDM_CORS_ORIGINS", f"{ALLOWED}, https://b.example")
    assert Settings().cors_origins == [ALLOWED, "https://b.example"]
    monkeypatch.setenv("HYDM_CORS_ORIGINS", json.dumps([ALLOWED]))
    assert Settings().cors_origins == [ALLOWED]
