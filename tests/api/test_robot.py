"""/v1/robot and /v1/robot/urdf: the model, and the same model as URDF checked by an independent parser."""

import math
import tomllib
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from conftest import ROBOT

from hydm_core import Robot, robot_to_urdf


def test_robot_reports_the_modified_dh_table_in_mm_and_degrees(client):
    body = client.get("/v1/robot").json()
    assert body["source"] == "default" and body["file"] is None
    assert body["convention"].startswith("modified DH")
    L = ROBOT.lengths
    expected = [  # paper, Table 1: (a_{i-1}, alpha_{i-1}, d_i)
        (0, 0, L.d1_mm),
        (0, 90, 0),
        (L.a2_mm, 0, 0),
        (L.a3_mm, 0, 0),
        (L.a4_mm, -90, L.d5_mm),
        (0, -90, L.d6_mm),
    ]
    for link, (a, alpha, d) in zip(body["links"], expected, strict=True):
        assert (link["a_mm"], link["alpha_deg"], link["d_mm"]) == pytest.approx((a, alpha, d))
        assert link["theta_offset_deg"] == 0
    assert body["links"][0]["limits_deg"] == [-90.0, 90.0]
    assert [link["continuous"] for link in body["links"]] == [False] * 5 + [True]
    assert body["tool"]["matrix"] == np.eye(4).tolist() and body["base"]["position_mm"] == [0.0, 0.0, 0.0]


def test_urdf_is_served_as_xml(client):
    response = client.get("/v1/robot/urdf")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("application/xml")
    assert ET.fromstring(response.text).tag == "robot"


# ------------------------------------------------------------------ independent URDF parser
def _rpy(roll, pitch, yaw):
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                              math.sin(yaw))  # fmt: skip
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _axis_angle(axis, angle):
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def urdf_fk(text, q_rad, tip="tool"):
    """FK [m] of a serial URDF from its root link to ``tip``: origin xyz/rpy, then rotation about axis."""
    root = ET.fromstring(text)
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain = []
    link = tip
    while link in joints:
        chain.append(joints[link])
        link = joints[link].find("parent").get("link")
    chain.reverse()
    T = np.eye(4)
    movable = 0
    for joint in chain:
        origin = joint.find("origin")
        step = np.eye(4)
        step[:3, :3] = _rpy(*map(float, origin.get("rpy").split()))
        step[:3, 3] = list(map(float, origin.get("xyz").split()))
        T = T @ step
        if joint.get("type") in ("revolute", "continuous"):
            motion = np.eye(4)
            motion[:3, :3] = _axis_angle(list(map(float, joint.find("axis").get("xyz").split())), q_rad[movable])
            T = T @ motion
            movable += 1
    assert movable == 6
    return T


def _robot_with_tool_and_base():
    data = tomllib.loads(resources.files("hydm_core").joinpath("robots/hydm.toml").read_text())
    data["tool"] = {"position_mm": [12.0, -30.0, 180.0], "euler_zyz_deg": [20.0, 35.0, -60.0]}
    data["base"] = {"position_mm": [500.0, 250.0, 1800.0], "euler_zyz_deg": [90.0, 10.0, 5.0]}
    return Robot.from_dict(data, source="parameters")


@pytest.mark.parametrize("robot", [ROBOT, _robot_with_tool_and_base()], ids=["default", "tool-and-base"])
def test_urdf_fk_from_an_independent_parser_matches_the_core(robot):
    text = robot_to_urdf(robot)
    rng = np.random.default_rng(11)
    q = rng.uniform(robot.limits_rad[:, 0], robot.limits_rad[:, 1], size=(25, 6))
    for qi in q:
        T_urdf = urdf_fk(text, qi)
        T_core = robot.fk(qi)
        np.testing.assert_allclose(T_urdf[:3, :3], T_core[:3, :3], atol=1e-12)
        np.testing.assert_allclose(T_urdf[:3, 3] * 1000.0, T_core[:3, 3], atol=1e-9)


def test_urdf_limits_are_in_radians_and_joint_6_is_continuous():
    root = ET.fromstring(robot_to_urdf(ROBOT))
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert joints["joint6"].get("type") == "continuous"
    assert joints["base_joint"].get("type") == "fixed" and joints["tool_joint"].get("type") == "fixed"
    limit = joints["joint2"].find("limit")
    assert float(limit.get("lower")) == pytest.approx(0.0)
    assert float(limit.get("upper")) == pytest.approx(math.radians(120))
    assert joints["joint6"].find("limit").get("lower") is None


def test_the_robot_says_where_its_parameters_came_from(tmp_path):
    from fastapi.testclient import TestClient

    from app.core.config import Settings
    from app.main import create_app
    from hydm_core import Robot

    robot_file = tmp_path / "my-arm.toml"
    robot_file.write_text(
        (Path(__file__).resolve().parents[2] / "hydm_core" / "robots" / "hydm.toml").read_text(encoding="utf-8")
    )
    for robot, source, file in (
        (Robot.default(), "default", None),
        (Robot.from_file(robot_file), "file", "my-arm.toml"),
        (Robot(lengths=Robot.default().lengths, limits_rad=Robot.default().limits_rad), "parameters", None),
    ):
        with TestClient(create_app(Settings(data_dir=tmp_path / "data"), robot=robot)) as c:
            body = c.get("/v1/robot").json()
        assert (body["source"], body["file"]) == (source, file)
