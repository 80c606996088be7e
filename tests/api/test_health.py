"""/healthz and /readyz."""

from conftest import assert_problem
from fastapi.testclient import TestClient

from app.main import create_app


def test_healthz_says_the_process_is_alive(client):
    assert client.get("/healthz").json() == {"status": "ok", "robot": None}


def test_readyz_names_the_loaded_robot(client):
    response = client.get("/readyz")
    assert response.status_code == 200
    assert response.json() == {"status": "ready", "robot": "HydM (illustrative lengths)"}


def test_readyz_is_503_until_the_lifespan_has_loaded_the_robot(settings):
    app = create_app(settings)  # no robot given: loaded at start-up
    bare = TestClient(app)  # not entered: the lifespan has not run
    assert_problem(bare.get("/readyz"), 503)
    assert_problem(bare.post("/v1/fk", json={"joints_deg": [0] * 6}), 503)
    with TestClient(app) as started:
        assert started.get("/readyz").json()["status"] == "ready"
