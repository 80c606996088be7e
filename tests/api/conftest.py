"""Shared fixtures of the API tests: one app over the default robot, small caps."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.core.config import Settings
from app.main import create_app
from hydm_core import Robot, matrix_to_euler_zyz

ROBOT = Robot.default()
MAX_BATCH = 50
MAX_BODY_BYTES = 64 * 1024
MAX_VERIFY_SAMPLES = 5000
JOINTS_DEG = [10.0, 60.0, -70.0, 10.0, -90.0, 30.0]


@pytest.fixture(scope="session")
def settings() -> Settings:
    return Settings(max_batch=MAX_BATCH, max_body_bytes=MAX_BODY_BYTES, max_verify_samples=MAX_VERIFY_SAMPLES)


@pytest.fixture(scope="session")
def client(settings):
    """In-process httpx client; the lifespan runs, server errors come back as responses."""
    with TestClient(create_app(settings, robot=ROBOT), raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="session")
def rng_joints_deg():
    """Random joint vectors inside the limits [deg], (40, 6)."""
    rng = np.random.default_rng(3)
    lower, upper = np.degrees(ROBOT.limits_rad).T
    margin = 0.02 * (upper - lower)
    return rng.uniform(lower + margin, upper - margin, size=(40, 6))


def pose_body(T, representation="euler_zyz_deg"):
    """A (4, 4) pose [mm] as the API's pose object in one representation."""
    from hydm_core import matrix_to_quaternion_wxyz

    body = {"position_mm": T[:3, 3].tolist()}
    if representation == "euler_zyz_deg":
        body["euler_zyz_deg"] = np.degrees(matrix_to_euler_zyz(T[:3, :3])).tolist()
    elif representation == "quaternion_wxyz":
        body["quaternion_wxyz"] = matrix_to_quaternion_wxyz(T[:3, :3]).tolist()
    else:
        body["rotation_matrix"] = T[:3, :3].tolist()
    return body


def assert_problem(response, status):
    """An RFC 9457 problem with this status, and nothing internal in it."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["status"] == status
    assert body["type"] and body["title"] and body["detail"]
    for leak in ("Traceback", 'File "', "/work/", "site-packages"):
        assert leak not in response.text
    return body
