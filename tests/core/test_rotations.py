"""Orientation conversions (``hydm_core._rotations``) against formulas written here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hydm_core import (
    QUATERNION_NORM_TOLERANCE,
    ROTATION_TOLERANCE,
    InvalidInputError,
    NotARotationError,
    check_rotation,
    euler_zyz_to_matrix,
    invert_transform,
    make_transform,
    matrix_to_euler_zyz,
    matrix_to_quaternion_wxyz,
    quaternion_wxyz_to_matrix,
    rotation_angle_between,
)

from .reference import rot_y4, rot_z4, rotation_angle, rotation_from_axis_angle


def rz(a: float) -> np.ndarray:
    return rot_z4(a)[:3, :3]


def ry(b: float) -> np.ndarray:
    return rot_y4(b)[:3, :3]


def zyz(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """Intrinsic z-y-z: Rot(z, alpha) Rot(y, beta) Rot(z, gamma) (HydM paper, Eq. 37)."""
    return rz(alpha) @ ry(beta) @ rz(gamma)


def quaternion_reference(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation of the unit quaternion (w, x, y, z) = (cos(t/2), sin(t/2) k): Rodrigues about k by t."""
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0:
        return np.eye(3)
    return rotation_from_axis_angle([x, y, z], 2 * math.atan2(n, w))


angle = st.floats(-math.pi, math.pi)
beta = st.floats(0.0, math.pi)
unit_quaternion = (
    st.lists(st.floats(-1, 1), min_size=4, max_size=4)
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: v / np.linalg.norm(v))
)


# --------------------------------------------------------------------- Euler
@settings(max_examples=200, deadline=None)
@given(a=angle, b=angle, g=angle)
def test_euler_zyz_matrix_is_rot_z_rot_y_rot_z(a, b, g):
    np.testing.assert_allclose(euler_zyz_to_matrix([a, b, g]), zyz(a, b, g), atol=1e-15)


def test_euler_zyz_element_2_1_is_the_corrected_one_not_the_paper_print():
    a, b, g = 0.3, 0.7, -1.1
    R = euler_zyz_to_matrix([a, b, g])
    corrected = math.sin(a) * math.cos(b) * math.cos(g) + math.cos(a) * math.sin(g)
    printed = math.cos(a) * math.sin(b) * math.cos(g) + math.cos(a) * math.sin(g)
    assert R[1, 0] == pytest.approx(corrected, abs=1e-15)
    assert abs(R[1, 0] - printed) > 0.1


def test_euler_alpha_is_the_heading_and_beta_the_tilt_of_the_tool_z_axis():
    # Paper §3.4: alpha = angle from x0 to the projection of z6 on x0y0, beta = angle between z0 and z6.
    z6 = np.array([1.0, 2.0, 2.0]) / 3.0
    R = euler_zyz_to_matrix([math.atan2(2, 1), math.acos(2 / 3), 0.4])
    np.testing.assert_allclose(R[:, 2], z6, atol=1e-15)
    alpha, b, _ = matrix_to_euler_zyz(R)
    assert alpha == pytest.approx(math.atan2(2, 1), abs=1e-15)
    assert b == pytest.approx(math.acos(2 / 3), abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(a=angle, b=beta, g=angle)
def test_matrix_to_euler_round_trip_reproduces_the_matrix(a, b, g):
    R = zyz(a, b, g)
    e = matrix_to_euler_zyz(R)
    assert 0.0 <= e[1] <= math.pi
    assert -math.pi <= e[0] <= math.pi and -math.pi <= e[2] <= math.pi
    np.testing.assert_allclose(zyz(*e), R, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(a=angle, b=st.floats(1e-6, math.pi - 1e-6), g=angle)
def test_matrix_to_euler_recovers_the_angles_away_from_gimbal_lock(a, b, g):
    assume(abs(abs(a) - math.pi) > 1e-9 and abs(abs(g) - math.pi) > 1e-9)
    e = matrix_to_euler_zyz(zyz(a, b, g))
    np.testing.assert_allclose(e, [a, b, g], atol=1e-9 / min(1.0, math.sin(b)) + 1e-12)


@pytest.mark.parametrize("locked_beta", [0.0, math.pi])
@pytest.mark.parametrize("a, g", [(0.0, 0.0), (0.5, 0.2), (-2.0, 3.0), (math.pi, -math.pi / 2)])
def test_gimbal_lock_sets_alpha_to_zero_and_gamma_carries_the_rotation(locked_beta, a, g):
    R = zyz(a, locked_beta, g)
    alpha, b, gamma = matrix_to_euler_zyz(R)
    assert alpha == 0.0
    assert b == pytest.approx(locked_beta, abs=1e-15)
    np.testing.assert_allclose(zyz(alpha, b, gamma), R, atol=1e-14)
    # At beta = 0 only alpha + gamma matters, at beta = pi only gamma - alpha.
    expected = a + g if locked_beta == 0.0 else g - a
    assert math.cos(gamma - expected) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("b", [1e-13, 1e-12, 1e-11, math.pi - 1e-13, math.pi - 1e-11, 1e-300])
@pytest.mark.parametrize("a, g", [(0.5, 0.2), (-2.0, 3.0), (1.3, -0.4)])
def test_near_gimbal_lock_the_triple_still_reproduces_the_matrix(b, a, g):
    R = zyz(a, b, g)
    e = matrix_to_euler_zyz(R)
    # Below sin(beta) = GIMBAL_LOCK_SIN_BETA = 1e-12 alpha is set to 0: the error is at most ~sin(beta).
    np.testing.assert_allclose(zyz(*e), R, atol=3e-12)
    assert rotation_angle(zyz(*e), R) <= 3e-12


@pytest.mark.parametrize("batch", [(), (1,), (3, 1, 2)])
def test_euler_conversions_broadcast_over_batch_shapes(batch):
    rng = np.random.default_rng(0)
    e = rng.uniform(-math.pi, math.pi, size=(*batch, 3))
    R = euler_zyz_to_matrix(e)
    assert R.shape == (*batch, 3, 3)
    back = matrix_to_euler_zyz(R)
    assert back.shape == (*batch, 3)
    for index in np.ndindex(*batch):
        np.testing.assert_allclose(R[index], zyz(*e[index]), atol=1e-15)
        np.testing.assert_allclose(zyz(*back[index]), R[index], atol=1e-12)


# --------------------------------------------------------------------- quaternions
@settings(max_examples=200, deadline=None)
@given(q=unit_quaternion)
def test_quaternion_to_matrix_matches_rodrigues_of_its_axis_and_angle(q):
    np.testing.assert_allclose(quaternion_wxyz_to_matrix(q), quaternion_reference(*q), atol=1e-12)


def test_quaternion_order_is_w_x_y_z():
    half = math.sqrt(0.5)
    np.testing.assert_allclose(quaternion_wxyz_to_matrix([half, 0, 0, half]), rz(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(quaternion_wxyz_to_matrix([1, 0, 0, 0]), np.eye(3), atol=0)


@settings(max_examples=200, deadline=None)
@given(q=unit_quaternion)
def test_matrix_to_quaternion_round_trip_is_canonical_with_w_nonnegative(q):
    R = quaternion_reference(*q)
    out = matrix_to_quaternion_wxyz(R)
    assert out[0] >= 0.0
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-15)
    expected = q if q[0] >= 0 else -q
    if abs(q[0]) > 1e-9:
        np.testing.assert_allclose(out, expected, atol=1e-12)
    np.testing.assert_allclose(quaternion_reference(*out), R, atol=1e-12)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]])
def test_matrix_to_quaternion_handles_half_turns(axis):
    R = rotation_from_axis_angle(axis, math.pi)
    q = matrix_to_quaternion_wxyz(R)
    assert q[0] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(abs(q[1:] @ (np.array(axis) / np.linalg.norm(axis))), 1.0, atol=1e-12)
    np.testing.assert_allclose(quaternion_reference(*q), R, atol=1e-12)


def test_a_quaternion_within_tolerance_of_unit_length_is_normalised():
    q = np.array([1.0, 2.0, 3.0, 4.0]) / math.sqrt(30.0) * (1 + 0.5 * QUATERNION_NORM_TOLERANCE)
    R = quaternion_wxyz_to_matrix(q)
    np.testing.assert_allclose(R, quaternion_reference(*(q / np.linalg.norm(q))), atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)


@pytest.mark.parametrize("scale", [1.1, 0.5, 1 + 3 * QUATERNION_NORM_TOLERANCE, 0.0])
def test_a_quaternion_beyond_tolerance_is_refused_with_how_far_off_it_is(scale):
    q = np.array([0.5, 0.5, 0.5, 0.5]) * scale
    with pytest.raises(NotARotationError) as info:
        quaternion_wxyz_to_matrix(q)
    assert info.value.deviation == pytest.approx(abs(scale - 1.0), rel=1e-9)
    assert f"{abs(scale - 1.0):.3g}" in str(info.value)


@pytest.mark.parametrize("bad", [[1, 0, 0], [1, 0, 0, float("nan")], "wxyz", [[1, 0, 0, 0], [1, 0]]])
def test_a_malformed_quaternion_is_refused_with_invalid_input_error(bad):
    with pytest.raises(InvalidInputError):
        quaternion_wxyz_to_matrix(bad)


@pytest.mark.parametrize("batch", [(), (1,), (3, 1, 2)])
def test_quaternion_conversions_broadcast_over_batch_shapes(batch):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(*batch, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    R = quaternion_wxyz_to_matrix(q)
    assert R.shape == (*batch, 3, 3)
    back = matrix_to_quaternion_wxyz(R)
    assert back.shape == (*batch, 4)
    for index in np.ndindex(*batch):
        np.testing.assert_allclose(R[index], quaternion_reference(*q[index]), atol=1e-12)
        np.testing.assert_allclose(back[index], q[index] * np.sign(q[index][0]), atol=1e-12)


# --------------------------------------------------------------------- check_rotation
def test_check_rotation_accepts_a_rotation_and_returns_it():
    R = rotation_from_axis_angle([1, 2, 3], 0.7)
    np.testing.assert_array_equal(check_rotation(R), R)


def test_check_rotation_accepts_a_deviation_within_the_tolerance():
    R = rotation_from_axis_angle([1, 2, 3], 0.7) * (1 + 0.4 * ROTATION_TOLERANCE)
    check_rotation(R)


@pytest.mark.parametrize("scale", [1 + 2 * ROTATION_TOLERANCE, 1.01, 0.9])
def test_check_rotation_refuses_a_scaled_matrix_and_says_how_far_off(scale):
    R = rotation_from_axis_angle([1, 2, 3], 0.7) * scale
    expected = float(np.max(np.abs(R.T @ R - np.eye(3))))  # = scale^2 - 1 on the diagonal
    assert expected == pytest.approx(abs(scale**2 - 1), rel=1e-9)
    with pytest.raises(NotARotationError) as info:
        check_rotation(R)
    assert info.value.deviation == pytest.approx(expected, rel=1e-9)
    assert f"{expected:.3g}" in str(info.value)
    assert f"{ROTATION_TOLERANCE:g}" in str(info.value)


@pytest.mark.parametrize(
    "R",
    [np.diag([1.0, 1.0, -1.0]), -np.eye(3), rotation_from_axis_angle([0, 1, 1], 1.0) @ np.diag([-1.0, 1, 1])],
    ids=["mirror z", "point reflection", "rotated mirror"],
)
def test_check_rotation_refuses_a_reflection(R):
    with pytest.raises(NotARotationError, match="determinant"):
        check_rotation(R)


def test_check_rotation_refuses_a_singular_matrix():
    with pytest.raises(NotARotationError):
        check_rotation(np.zeros((3, 3)))


def test_check_rotation_names_the_batch_index_of_the_bad_matrix():
    batch = np.stack([np.eye(3)] * 6).reshape(2, 3, 3, 3)
    batch[1, 2] *= 1.5
    with pytest.raises(NotARotationError, match=r"\(1, 2\)"):
        check_rotation(batch)


@pytest.mark.parametrize("bad", [np.eye(4), np.eye(3)[:2], [[1, 0, 0], [0, 1, 0], [0, 0, float("inf")]], "R"])
def test_check_rotation_refuses_malformed_input_with_invalid_input_error(bad):
    with pytest.raises(InvalidInputError):
        check_rotation(bad)


def test_check_rotation_refuses_complex_input():
    with pytest.raises(InvalidInputError):
        check_rotation(np.eye(3) + 1e-3j)


# --------------------------------------------------------------------- transforms
@settings(max_examples=100, deadline=None)
@given(axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1),
       t=angle, p=st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3))  # fmt: skip
def test_invert_transform_is_the_matrix_inverse(axis, t, p):
    T = make_transform(rotation_from_axis_angle(axis, t), p)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-11)
    np.testing.assert_allclose(invert_transform(T), np.linalg.inv(T), atol=1e-9)


def test_make_transform_broadcasts_one_rotation_over_many_positions():
    T = make_transform(np.eye(3), np.arange(6.0).reshape(2, 3))
    assert T.shape == (2, 4, 4)
    np.testing.assert_array_equal(T[1, :3, 3], [3.0, 4.0, 5.0])
    np.testing.assert_array_equal(T[:, 3], [[0, 0, 0, 1], [0, 0, 0, 1]])


@pytest.mark.parametrize("t", [0.0, 1e-9, 1e-4, 0.5, 2.0, math.pi - 1e-6, math.pi])
def test_rotation_angle_between_is_the_angle_of_the_relative_rotation(t):
    R_a = rotation_from_axis_angle([1, 2, 3], 0.4)
    R_b = R_a @ rotation_from_axis_angle([-1, 0, 2], t)
    # 2 asin(|R_a - R_b|_F / sqrt 8) is exact for small angles and keeps half the digits near pi.
    tolerance = 1e-7 if t > 3.0 else 1e-15
    assert rotation_angle_between(R_a, R_b) == pytest.approx(t, rel=1e-9, abs=tolerance)
