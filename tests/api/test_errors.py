"""Every bad-input class gets its 4xx as RFC 9457 problem details, never a 500 (app/core/errors.py, middleware)."""

import json

import numpy as np
import pytest
from conftest import JOINTS_DEG, MAX_BODY_BYTES, ROBOT, assert_problem
from fastapi.testclient import TestClient

from app.core.config import Settings
from app.main import create_app

JSON = {"content-type": "application/json"}
POSE = {"position_mm": [1200.0, 150.0, 900.0], "euler_zyz_deg": [15.0, 120.0, -30.0]}


def ik(client, pose, **extra):
    return client.post("/v1/ik", json={"pose": pose, **extra})


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"])
@pytest.mark.parametrize("route", ["/v1/fk", "/v1/fk/batch", "/v1/jacobian"])
def test_non_finite_and_overflowing_numbers_are_422_at_their_path(client, literal, route):
    joints = f"[0, {literal}, 0, 0, 0, 0]"
    body = f'{{"joints_deg": [{joints}]}}' if route.endswith("batch") else f'{{"joints_deg": {joints}}}'
    problem = assert_problem(client.post(route, content=body, headers=JSON), 422)
    loc = ["body", "joints_deg", 0, 1] if route.endswith("batch") else ["body", "joints_deg", 1]
    assert problem["errors"][0]["loc"] == loc and problem["errors"][0]["type"] == "finite_number"


@pytest.mark.parametrize(
    ("joints", "error_type"),
    [
        (["1", 0, 0, 0, 0, 0], "float_type"),
        ([None, 0, 0, 0, 0, 0], "float_type"),
        ([True, 0, 0, 0, 0, 0], "float_type"),
        ([0] * 5, "too_short"),
        ([0] * 7, "too_long"),
        (None, "list_type"),
        ("000000", "list_type"),
        ([2e4, 0, 0, 0, 0, 0], "less_than_equal"),
    ],
    ids=["string", "null", "bool", "five", "seven", "null-list", "string-list", "beyond-physical-range"],
)
def test_wrong_types_lengths_and_ranges_of_joints_are_422(client, joints, error_type):
    problem = assert_problem(client.post("/v1/fk", json={"joints_deg": joints}), 422)
    assert problem["errors"][0]["type"] == error_type
    assert problem["errors"][0]["loc"][:2] == ["body", "joints_deg"]


def test_unknown_fields_are_422_naming_the_field(client):
    problem = assert_problem(client.post("/v1/fk", json={"joints_deg": JOINTS_DEG, "speed": 1}), 422)
    assert problem["errors"][0]["loc"] == ["body", "speed"] and problem["errors"][0]["type"] == "extra_forbidden"
    problem = assert_problem(ik(client, {**POSE, "frame": "tool"}), 422)
    assert problem["errors"][0]["loc"] == ["body", "pose", "frame"]
    problem = assert_problem(client.post("/v1/ik/batch", json={"poses": [POSE], "extra": 1}), 422)
    assert problem["errors"][0]["loc"] == ["body", "extra"]


def test_a_pose_without_an_orientation_or_with_two_is_422_naming_the_fields(client):
    problem = assert_problem(ik(client, {"position_mm": [0, 0, 0]}), 422)
    assert problem["errors"][0]["loc"] == ["body", "pose"] and problem["errors"][0]["type"] == "orientation_choice"
    assert "got none" in problem["errors"][0]["msg"]
    problem = assert_problem(ik(client, {**POSE, "quaternion_wxyz": [1, 0, 0, 0]}), 422)
    assert "got euler_zyz_deg, quaternion_wxyz" in problem["errors"][0]["msg"]


def test_a_matrix_that_is_not_a_rotation_is_422_saying_how_far_off(client):
    sheared = [[1, 0.01, 0], [0, 1, 0], [0, 0, 1]]
    problem = assert_problem(ik(client, {"position_mm": [1200, 0, 900], "rotation_matrix": sheared}), 422)
    error = problem["errors"][0]
    assert error["loc"] == ["body", "pose", "rotation_matrix"] and error["type"] == "not_a_rotation"
    assert error["deviation"] == pytest.approx(0.01, rel=0.05) and "max |R^T R - I|" in error["msg"]
    reflection = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]
    problem = assert_problem(ik(client, {"position_mm": [1200, 0, 900], "rotation_matrix": reflection}), 422)
    assert "determinant" in problem["errors"][0]["msg"] and problem["errors"][0]["deviation"] is None


def test_a_quaternion_is_normalised_only_within_tolerance(client):
    near = [1 + 5e-7, 0, 0, 0]
    assert ik(client, {"position_mm": [1200, 0, 900], "quaternion_wxyz": near}).status_code == 200
    problem = assert_problem(ik(client, {"position_mm": [1200, 0, 900], "quaternion_wxyz": [0.9, 0, 0, 0]}), 422)
    error = problem["errors"][0]
    assert error["loc"] == ["body", "pose", "quaternion_wxyz"] and error["deviation"] == pytest.approx(0.1)
    assert "off unit length by 0.1" in error["msg"]


def test_wrong_content_types_are_415(client):
    body = json.dumps({"joints_deg": JOINTS_DEG})
    for headers in ({"content-type": "text/plain"}, {"content-type": "application/x-www-form-urlencoded"}, {}):
        assert_problem(client.post("/v1/fk", content=body, headers=headers), 415)
    assert_problem(client.post("/v1/ik/batch", content=body, headers={"content-type": "text/csv"}), 415)
    ok = client.post("/v1/fk", content=body, headers={"content-type": "application/json; charset=utf-8"})
    assert ok.status_code == 200


def _chunks(count, size=4096):
    for _ in range(count):
        yield b" " * size


def test_bodies_over_the_byte_cap_are_413_by_length_and_when_streamed(client):
    big = json.dumps({"joints_deg": JOINTS_DEG}) + " " * MAX_BODY_BYTES
    assert_problem(client.post("/v1/fk", content=big, headers=JSON), 413)
    streamed = client.post("/v1/ik/batch", content=_chunks(MAX_BODY_BYTES // 4096 + 2), headers=JSON)
    assert "content-length" not in streamed.request.headers
    assert_problem(streamed, 413)


def test_malformed_empty_and_huge_integer_bodies_are_4xx(client):
    assert assert_problem(client.post("/v1/fk", content='{"joints_deg": [0,', headers=JSON), 422)["errors"]
    assert assert_problem(client.post("/v1/fk", headers=JSON), 422)["errors"][0]["loc"] == ["body"]
    assert assert_problem(client.post("/v1/ik/batch", headers=JSON), 422)["errors"][0]["loc"] == ["body"]
    huge = '{"joints_deg": [%s, 0, 0, 0, 0, 0]}' % ("9" * 5000)
    assert_problem(client.post("/v1/fk", content=huge, headers=JSON), 400)
    assert_problem(client.post("/v1/fk/batch", content='{"joints_deg": [[%s,0,0,0,0,0]]}' % ("9" * 5000),
                               headers=JSON), 422)  # fmt: skip


def test_unknown_paths_and_methods_are_problems_too(client):
    assert_problem(client.get("/v1/nope"), 404)
    response = client.get("/v1/fk")
    assert_problem(response, 405)
    assert "POST" in response.headers["allow"]


def test_an_unexpected_exception_is_a_bare_500_without_internals():
    class Broken:
        name = "broken"

        def fk(self, q):
            raise RuntimeError("secret /etc/internal detail")

        def __getattr__(self, item):
            raise RuntimeError("secret /etc/internal detail")

    with TestClient(create_app(Settings(), robot=Broken())) as c:
        response = c.post("/v1/fk", json={"joints_deg": JOINTS_DEG, "include_frames": False})
    problem = assert_problem(response, 500)
    assert "secret" not in response.text and "RuntimeError" not in response.text
    assert problem["detail"] == "An unexpected error occurred"


def test_no_client_input_here_yields_nan_or_infinity_in_a_response(client):
    # Boundary inputs: at the wrist singularity, at gimbal lock, far away, at the physical bounds.
    singular = client.post("/v1/jacobian", json={"joints_deg": [0, 90, -90, 0, 0, 0]})
    far = ik(client, {"position_mm": [1e6, -1e6, 1e6], "euler_zyz_deg": [1e4, -1e4, 1e4]}, all_solutions=True)
    vertical = ik(client, {"position_mm": [0, 0, 3000], "quaternion_wxyz": [1, 0, 0, 0]}, all_solutions=True)
    fk = client.post("/v1/fk", json={"joints_deg": [1e4, -1e4, 1e4, -1e4, 1e4, -1e4]})
    for response in (singular, far, vertical, fk):
        assert response.status_code == 200, response.text
        for token in ("NaN", "Infinity"):
            assert token not in response.text


def test_a_non_finite_number_from_the_core_is_a_500_never_a_silent_null(monkeypatch):
    # A core bug that returned NaN must not reach a controller as "null" (or as invalid JSON).
    monkeypatch.setattr(type(ROBOT), "fk", lambda self, q: np.full((*np.shape(q)[:-1], 4, 4), np.nan))
    with TestClient(create_app(Settings(), robot=ROBOT), raise_server_exceptions=False) as c:
        single = c.post("/v1/fk", json={"joints_deg": JOINTS_DEG, "include_frames": False})
        batch = c.post("/v1/fk/batch", json={"joints_deg": [JOINTS_DEG, JOINTS_DEG]})
    for response in (single, batch):
        assert_problem(response, 500)
