"""Geometric Jacobian and manipulability (``hydm_core._jacobian``) against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from hydm_core import NEAR_SINGULAR_SIGMA, Robot

from .reference import reference_fk, rot_x4, trans4
from .strategies import joints_any, link_lengths, make_robot

STEP = 1e-6  # [rad]


def numerical_jacobian(robot, q) -> np.ndarray:
    """Central differences of the reference FK: rows dp/dq [mm/rad], then omega from dR R^T [rad/rad]."""
    J = np.zeros((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = STEP
        T_plus = reference_fk(robot.lengths, q + dq, robot.T_world_base, robot.T_flange_tool)
        T_minus = reference_fk(robot.lengths, q - dq, robot.T_world_base, robot.T_flange_tool)
        J[:3, i] = (T_plus[:3, 3] - T_minus[:3, 3]) / (2 * STEP)
        R = reference_fk(robot.lengths, q, robot.T_world_base, robot.T_flange_tool)[:3, :3]
        dR = (T_plus[:3, :3] - T_minus[:3, :3]) / (2 * STEP)
        W = dR @ R.T  # skew-symmetric [omega]_x
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@settings(max_examples=100, deadline=None)
@given(lengths=link_lengths(), q=joints_any)
def test_jacobian_matches_central_differences_of_the_fk(lengths, q):
    robot = make_robot(lengths)
    J = robot.jacobian(q)
    assert J.shape == (6, 6)
    scale = sum(abs(v) for v in vars(lengths).values())
    np.testing.assert_allclose(J[:3], numerical_jacobian(robot, q)[:3], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(J[3:], numerical_jacobian(robot, q)[3:], rtol=0, atol=1e-7)


def test_jacobian_includes_the_base_and_the_tool():
    robot = make_robot(T_world_base=rot_x4(0.5) @ trans4(100, 0, 0), T_flange_tool=trans4(0, 20, 150))
    q = np.radians([10, 50, -60, 20, -80, 30])
    np.testing.assert_allclose(robot.jacobian(q), numerical_jacobian(robot, q), atol=1e-5)


@pytest.mark.parametrize("batch", [(), (1,), (3, 1, 2)])
def test_jacobian_broadcasts_over_batch_shapes(batch):
    robot = make_robot()
    rng = np.random.default_rng(2)
    q = rng.uniform(-math.pi, math.pi, size=(*batch, 6))
    J = robot.jacobian(q)
    assert J.shape == (*batch, 6, 6)
    for index in np.ndindex(*batch):
        np.testing.assert_allclose(J[index], numerical_jacobian(robot, q[index]), atol=1e-5)


def scaled_sigmas(robot, q) -> np.ndarray:
    J = numerical_jacobian(robot, q)
    J[:3] /= robot.lengths.a2_mm + robot.lengths.a3_mm
    return np.linalg.svd(J, compute_uv=False)


def test_manipulability_measures_are_those_of_the_length_scaled_jacobian():
    robot = make_robot()
    q = np.radians([10, 50, -60, 20, -80, 30])
    m = robot.manipulability(q)
    sigma = scaled_sigmas(robot, q)
    assert float(m.min_singular_value) == pytest.approx(sigma[-1], rel=1e-6)
    assert float(m.condition_number) == pytest.approx(sigma[0] / sigma[-1], rel=1e-6)
    assert float(m.yoshikawa) == pytest.approx(np.prod(sigma), rel=1e-6)
    assert not bool(m.near_singular)


@pytest.mark.parametrize("joint, values", [(4, [-0.5, -0.1, -1e-2, -1e-4, 0.0]), (2, [-0.5, -0.1, -1e-2, -1e-4, 0.0])])
def test_manipulability_falls_to_zero_at_the_wrist_and_elbow_singularities(joint, values):
    robot = make_robot()
    q = np.radians([10.0, 50.0, -60.0, 20.0, -80.0, 30.0])
    previous = math.inf
    for value in values:
        q[joint] = value
        m = robot.manipulability(q)
        sigma_min = float(m.min_singular_value)
        assert sigma_min <= previous + 1e-12
        previous = sigma_min
        assert sigma_min == pytest.approx(scaled_sigmas(robot, q)[-1], abs=1e-6)
    assert previous <= 1e-9
    assert bool(m.near_singular)
    assert float(m.yoshikawa) <= 1e-9
    assert float(m.condition_number) > 1e8


def test_near_singular_flag_follows_the_threshold():
    robot = make_robot()
    q = np.radians([10.0, 50.0, -60.0, 20.0, -80.0, 30.0])
    theta5 = np.linspace(-0.5, 0.0, 51)
    qs = np.repeat(q[None], 51, axis=0)
    qs[:, 4] = theta5
    m = robot.manipulability(qs)
    np.testing.assert_array_equal(m.near_singular, m.min_singular_value < NEAR_SINGULAR_SIGMA)
    assert m.near_singular[-1] and not m.near_singular[0]


def test_the_condition_number_is_infinite_at_an_exact_singularity():
    robot = Robot.default()
    singular = np.zeros(6)  # theta3 = 0 (full stretch) and theta5 = 0 (wrist axes aligned)
    m = robot.manipulability(singular)
    assert np.isinf(m.condition_number) and bool(m.near_singular)
    regular = robot.manipulability(np.radians([10, 60, -70, 10, -90, 30]))
    assert np.isfinite(regular.condition_number) and not bool(regular.near_singular)
