"""Closed-form inverse kinematics, every branch (paper §3.3, made robust).

The derivation is the paper's (Eqs. 5-11 on ``1T6``), with these departures, each
for robustness (see ``docs/paper-notes.md``):

* every angle comes from ``atan2`` of a sine and cosine pair, never from
  ``arctan``/``arccos``/``arcsin``, so no quadrant or precision is lost;
* all 8 branches are enumerated: theta1 and theta1 + pi ("front"/"back"),
  theta3 of either sign ("elbow-"/"elbow+"), theta5 of either sign ("wrist-"/"wrist+");
* theta6 comes from ``atan2`` of Eq. (11) and its companion ``-s5 s6 = o'_y``
  (element (2,2) of ``1T6``), which replaces the sign rule of Eqs. (35)-(36);
* theta4 = theta234 - theta2 - theta3, with theta234 from Eqs. (15)-(16), instead
  of Eqs. (29)-(34) (same result, fewer operations, no ``arcsin`` branch loss);
* at the reach boundary a cosine of theta3 a hair past +-1 (within
  ``REACH_TOLERANCE_MM`` of the boundary) is clipped, not turned into NaN.

Branch index ``b = 4 * shoulder + 2 * wrist + elbow`` (each bit 0 for the first
name), labels in :data:`BRANCH_LABELS`. The paper's single branch is
``front/elbow-/wrist-`` whenever its theta1 = arctan(...) lands on the front side.

Units: poses (..., 4, 4) [mm], joints [rad], residuals [mm] and [deg].
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._errors import InvalidInputError
from ._fk import is_identity
from ._rotations import ROTATION_TOLERANCE, as_finite_array, check_rotation, invert_transform

if TYPE_CHECKING:
    from ._robot import Robot

REACH_TOLERANCE_MM = 1e-6
"""A wrist centre this close beyond the elbow's reach is treated as on the boundary [mm]."""
WRIST_SINGULAR_SIN = 1e-7
"""``|sin theta5|`` below this is the wrist singularity (axes 4 and 6 aligned) [-]."""
SHOULDER_SINGULAR_MM = 1e-9
"""Wrist centre this close to the z0 axis: theta1 is free and taken from the seed [mm]."""
RESIDUAL_POSITION_MM = 1e-4
"""A branch whose FK misses the target by more than this is not a solution [mm]."""
RESIDUAL_ORIENTATION_DEG = 1e-4
"""A branch whose FK misses the target orientation by more than this is not a solution [deg]."""
_BOTTOM_ROW_TOLERANCE = 1e-9

BRANCH_LABELS: tuple[str, ...] = tuple(
    f"{shoulder}/elbow{elbow}/wrist{wrist}"
    for shoulder in ("front", "back")
    for wrist in ("-", "+")
    for elbow in ("-", "+")
)
"""Label of each branch index (see the module docstring)."""

JOINT_NAMES = ("theta1", "theta2", "theta3", "theta4", "theta5", "theta6")


class IKStatus(enum.IntEnum):
    """Why a pose has (or has no) solution. Values are stable; see :data:`STATUS_CODES`."""

    REACHABLE = 0
    OUT_OF_REACH = 1
    WRIST_SINGULAR = 2
    OUTSIDE_LIMITS = 3


STATUS_CODES = {
    IKStatus.REACHABLE: "reachable",
    IKStatus.OUT_OF_REACH: "out_of_reach",
    IKStatus.WRIST_SINGULAR: "wrist_singular",
    IKStatus.OUTSIDE_LIMITS: "outside_limits",
}
"""Stable string code of each status, for APIs and logs."""


@dataclass(frozen=True, eq=False)
class IKResult:
    """All IK branches of a batch of poses, and the chosen solution.

    Shapes: ``B`` is the batch shape of the poses (``()`` for one pose).

    Attributes:
        joints: chosen solution [rad], ``B + (6,)``; NaN where unreachable.
        reachable: ``B``; a within-limits solution exists.
        status: ``B`` int8, an :class:`IKStatus` value.
        branch: ``B`` int8, index of the chosen branch, or for an unreachable pose
            the branch nearest to feasible (least limit excess), -1 if none solves.
        solutions: every branch [rad], ``B + (8, 6)``; NaN where a branch has none.
        solvable: ``B + (8,)``; the branch solves the pose (reach and residual ok).
        within_limits: ``B + (8,)``; solvable and inside the joint limits.
        position_error_mm: FK residual of each branch [mm], ``B + (8,)``.
        orientation_error_deg: FK residual of each branch [deg], ``B + (8,)``.
        reach_excess_mm: how far the wrist centre lies outside the elbow's reach
            annulus for each branch [mm], ``B + (8,)`` (<= 0 inside).
        wrist_singular: ``B``; ``|sin theta5| < WRIST_SINGULAR_SIN``.
        limits_rad: the robot's limits (6, 2), kept to explain violations.
        continuous: the robot's continuous-joint flags.

    The residuals come from the closed-form FK (Eq. 1) evaluated on each branch's
    sines and cosines; they certify the branch to rounding and expose clipping at
    the reach boundary.
    """

    joints: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    status: NDArray[np.int8]
    branch: NDArray[np.int8]
    solutions: NDArray[np.float64]
    solvable: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    position_error_mm: NDArray[np.float64]
    orientation_error_deg: NDArray[np.float64]
    reach_excess_mm: NDArray[np.float64]
    wrist_singular: NDArray[np.bool_]
    limits_rad: NDArray[np.float64]
    continuous: tuple[bool, ...]

    labels = BRANCH_LABELS

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape ``B``."""
        return self.reachable.shape

    def limit_excess(self) -> NDArray[np.float64]:
        """Per branch and joint, how far outside its limits [rad], ``B + (8, 6)`` (0 inside, NaN unsolved)."""
        q = self.solutions
        lower, upper = self.limits_rad[:, 0], self.limits_rad[:, 1]
        tiny = np.finfo(np.float64).tiny
        excess = np.where(
            q >= upper, np.maximum(q - upper, tiny), np.where(q <= lower, np.minimum(q - lower, -tiny), 0.0)
        )
        excess = np.where(np.asarray(self.continuous), 0.0, excess)
        return np.where(np.isnan(q), np.nan, excess)

    def code(self, index: tuple[int, ...] = ()) -> str:
        """Stable status code of one pose (``"reachable"``, ``"out_of_reach"``, ...)."""
        return STATUS_CODES[IKStatus(int(self.status[index]))]

    def message(self, index: tuple[int, ...] = ()) -> str:
        """Human explanation of one pose's status (index into the batch shape)."""
        status = IKStatus(int(self.status[index]))
        branch = int(self.branch[index])
        if status is IKStatus.REACHABLE:
            return f"reachable on branch {BRANCH_LABELS[branch]}"
        if status is IKStatus.WRIST_SINGULAR:
            return (
                "wrist singular: sin(theta5) is 0, joint axes 4 and 6 align and the posture "
                "has no unique solution (theta5 = 0 or 180 deg, outside any sensible limits)"
            )
        if status is IKStatus.OUT_OF_REACH:
            excess = float(np.min(self.reach_excess_mm[index]))
            return f"out of reach: the wrist centre is {excess:.1f} mm outside the arm's reach for this posture"
        excess = self.limit_excess()[index + (branch,)]
        parts = []
        for j in np.flatnonzero(excess != 0.0):
            lo, hi = np.degrees(self.limits_rad[j])
            value = float(np.degrees(self.solutions[index + (branch, j)]))
            side = f"above the upper limit {hi:g}" if excess[j] > 0 else f"below the lower limit {lo:g}"
            parts.append(
                f"joint {j + 1} (theta{j + 1}) = {value:.2f} deg is {abs(np.degrees(excess[j])):.2f} deg {side} deg"
            )
        return f"reachable only outside the joint limits; nearest branch {BRANCH_LABELS[branch]}: " + "; ".join(parts)


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles [rad] wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def validate_poses(T: ArrayLike, name: str = "T_world_tool") -> NDArray[np.float64]:
    """Check rigid transforms (..., 4, 4): finite, proper rotation, bottom row [0 0 0 1]."""
    T = as_finite_array(T, name, (4, 4))
    bottom = np.abs(T[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0]))
    if np.any(bottom > _BOTTOM_ROW_TOLERANCE):
        index = (
            tuple(int(i) for i in np.argwhere(np.any(bottom > _BOTTOM_ROW_TOLERANCE, axis=-1))[0]) if T.ndim > 2 else ()
        )
        where = f" at batch index {index}" if index else ""
        raise InvalidInputError(f"{name}{where}: bottom row must be [0, 0, 0, 1]")
    check_rotation(T[..., :3, :3], name=f"{name} rotation", tolerance=ROTATION_TOLERANCE)
    return T


def to_flange_in_base(robot: Robot, T_world_tool: NDArray[np.float64]) -> NDArray[np.float64]:
    """``T_base_flange = T_world_base^-1 T_world_tool T_flange_tool^-1`` (skipping identities)."""
    T = T_world_tool
    if not is_identity(robot.T_world_base):
        T = invert_transform(robot.T_world_base) @ T
    if not is_identity(robot.T_flange_tool):
        T = T @ invert_transform(robot.T_flange_tool)
    return T


def solve_ik(robot: Robot, T_world_tool: ArrayLike, seed: ArrayLike | None = None) -> IKResult:
    """Every IK branch of poses ``T_world_tool`` (..., 4, 4) [mm]; see :class:`IKResult`.

    Args:
        robot: the arm.
        T_world_tool: target TCP poses in the world frame, (..., 4, 4) [mm].
        seed: joints [rad] broadcastable to (..., 6); the chosen solution is the
            within-limits branch nearest to it, and each continuous joint takes the
            2 pi-equivalent nearest to it. Default: the centre of the limits.

    Raises:
        InvalidInputError: wrong shape, non-finite values, bottom row not [0 0 0 1].
        NotARotationError: a rotation block is not orthonormal with det +1.
    """
    T = validate_poses(T_world_tool)
    seed_arr = None if seed is None else as_finite_array(seed, "seed", (6,))
    if T.shape == (4, 4) and (seed_arr is None or seed_arr.shape == (6,)):
        from ._ik_scalar import solve_one

        return solve_one(robot, to_flange_in_base(robot, T), seed_arr)
    return _solve_batch(robot, to_flange_in_base(robot, T), seed_arr)


def _solve_batch(robot: Robot, T: NDArray[np.float64], seed: NDArray[np.float64] | None) -> IKResult:
    L = robot.lengths
    a2, a3, a4, d1, d5, d6 = L.a2_mm, L.a3_mm, L.a4_mm, L.d1_mm, L.d5_mm, L.d6_mm
    batch = T.shape[:-2]
    T = T.reshape(-1, 4, 4)
    nx, ny, nz = T[:, 0, 0, None], T[:, 1, 0, None], T[:, 2, 0, None]
    ox, oy, oz = T[:, 0, 1, None], T[:, 1, 1, None], T[:, 2, 1, None]
    ax, ay, az = T[:, 0, 2, None], T[:, 1, 2, None], T[:, 2, 2, None]
    px, py, pz = T[:, 0, 3, None], T[:, 1, 3, None], T[:, 2, 3, None]
    if seed is None:
        seed_flat = np.broadcast_to(robot.limit_centre_rad, (T.shape[0], 6))
    else:
        seed_flat = np.broadcast_to(seed, batch + (6,)).reshape(-1, 6)

    # theta1 (Eq. 12 via atan2): the wrist centre O5 = p - d6 a lies in the arm plane.
    wx, wy = px - d6 * ax, py - d6 * ay  # (N, 1)
    radius = np.hypot(wx, wy)
    shoulder_free = radius < SHOULDER_SINGULAR_MM
    theta1_front = np.arctan2(wy, wx)
    safe_radius = np.where(shoulder_free, 1.0, radius)
    c1, s1 = wx / safe_radius, wy / safe_radius
    if shoulder_free.any():
        theta1_front = np.where(shoulder_free, seed_flat[:, :1], theta1_front)
        c1 = np.where(shoulder_free, np.cos(theta1_front), c1)
        s1 = np.where(shoulder_free, np.sin(theta1_front), s1)
    sign = np.array([1.0, -1.0])  # front, back: theta1 and theta1 + pi
    c1, s1 = c1 * sign, s1 * sign  # (N, 2)
    theta1 = np.stack([theta1_front[:, 0], _wrap(theta1_front[:, 0] + np.pi)], axis=-1)

    # Target seen from frame {1}: columns of 0T1^-1 0T6' (Eq. 3).
    a1x = ax * c1 + ay * s1
    c5 = -ax * s1 + ay * c1  # Eq. (9)
    p1x = px * c1 + py * s1
    n1y = -nx * s1 + ny * c1  # Eq. (11) right-hand side
    o1y = -ox * s1 + oy * c1

    # theta5 of either sign (Eq. 14 gives only the negative one).
    s5_abs = np.sqrt(np.maximum(0.0, 1.0 - c5 * c5))
    wrist_singular = s5_abs[:, 0] < WRIST_SINGULAR_SIN
    s5_abs = np.where(s5_abs < WRIST_SINGULAR_SIN, np.nan, s5_abs)
    s5 = s5_abs[:, :, None] * np.array([-1.0, 1.0])  # (N, 2 shoulder, 2 wrist)
    c5w = c5[:, :, None]
    theta5 = np.arctan2(s5, c5w)
    c234 = -a1x[:, :, None] / s5  # Eq. (15)
    s234 = -az[:, :, None] / s5  # Eq. (16)
    theta234 = np.arctan2(s234, c234)
    c6 = n1y[:, :, None] / s5  # Eq. (11)
    s6 = -o1y[:, :, None] / s5  # element (2,2) of 1T6: -s5 s6 = o'_y in {1}
    theta6 = np.arctan2(s6, c6)

    # Eqs. (17)-(20): the planar two-link problem for theta2, theta3.
    c234s5 = -a1x[:, :, None]
    m = p1x[:, :, None] - a4 * c234 + d5 * s234 + d6 * c234s5
    n = pz[:, :, None] - d1 - a4 * s234 - d5 * c234 + d6 * s234 * s5
    rho = np.hypot(m, n)
    reach_excess = np.maximum(rho - (a2 + a3), abs(a2 - a3) - rho)  # (N, 2, 2)
    in_reach = reach_excess <= REACH_TOLERANCE_MM
    c3 = np.clip((m * m + n * n - a2 * a2 - a3 * a3) / (2.0 * a2 * a3), -1.0, 1.0)  # Eq. (21)
    s3 = np.sqrt(1.0 - c3 * c3)[..., None] * np.array([-1.0, 1.0])  # (N, 2, 2, 2 elbow)
    c3 = c3[..., None]
    theta3 = np.arctan2(s3, c3)
    k1 = a2 + a3 * c3
    k2 = a3 * s3
    m4, n4 = m[..., None], n[..., None]
    sin2_num, cos2_num = n4 * k1 - m4 * k2, m4 * k1 + n4 * k2
    theta2 = np.arctan2(sin2_num, cos2_num)  # Eqs. (23)-(24)
    theta4 = _wrap(theta234[..., None] - theta2 - theta3)

    # Residuals: closed-form FK (Eqs. 1, 4) on each branch's sines and cosines.
    # theta2's sine and cosine from Eqs. (23)-(24), normalised (no extra trig).
    h2 = np.hypot(sin2_num, cos2_num)
    c2, s2 = cos2_num / h2, sin2_num / h2
    c23 = c2 * c3 - s2 * s3
    s23 = s2 * c3 + c2 * s3
    c234e, s234e, s5e = c234[..., None], s234[..., None], s5[..., None]
    fx = a2 * c2 + a3 * c23 + a4 * c234e - d5 * s234e - d6 * c234e * s5e
    fz = a2 * s2 + a3 * s23 + a4 * s234e + d5 * c234e - d6 * s234e * s5e + d1
    pos_err = np.hypot(fx - p1x[:, :, None, None], fz - pz[:, :, None, None])  # p1y matches by theta1
    norm6 = np.hypot(c6, s6)
    c6n, s6n = c6 / norm6, s6 / norm6
    n1x = nx * c1 + ny * s1
    o1x = ox * c1 + oy * s1
    c5c6, c5s6 = c5w * c6n, c5w * s6n
    ori_sq = (
        (c234 * c5c6 + s234 * s6n - n1x[:, :, None]) ** 2
        + (-c234 * c5s6 + s234 * c6n - o1x[:, :, None]) ** 2
        + (s234 * c5c6 - c234 * s6n - nz[:, :, None]) ** 2
        + (-s234 * c5s6 - c234 * c6n - oz[:, :, None]) ** 2
        + (s5 * c6n - n1y[:, :, None]) ** 2
        + (-s5 * s6n - o1y[:, :, None]) ** 2
        + (c234 * s5 + a1x[:, :, None]) ** 2
        + (s234 * s5 + az[:, :, None]) ** 2
    )
    ori_err = np.degrees(2.0 * np.arcsin(np.minimum(np.sqrt(ori_sq) / np.sqrt(8.0), 1.0)))

    N = T.shape[0]
    solutions = np.empty((N, 2, 2, 2, 6))
    solutions[..., 0] = theta1[:, :, None, None]
    solutions[..., 1] = theta2
    solutions[..., 2] = theta3
    solutions[..., 3] = theta4
    solutions[..., 4] = theta5[..., None]
    solutions[..., 5] = theta6[..., None]
    solutions = solutions.reshape(N, 8, 6)
    position_error = pos_err.reshape(N, 8)
    orientation_error = np.broadcast_to(ori_err[..., None], (N, 2, 2, 2)).reshape(N, 8)
    reach_excess8 = np.broadcast_to(reach_excess[..., None], (N, 2, 2, 2)).reshape(N, 8)
    solvable = (
        np.broadcast_to(in_reach[..., None], (N, 2, 2, 2)).reshape(N, 8)
        & (position_error <= RESIDUAL_POSITION_MM)
        & (orientation_error <= RESIDUAL_ORIENTATION_DEG)
    )
    solutions[~solvable] = np.nan
    return _choose(
        robot, batch, solutions, solvable, position_error, orientation_error, reach_excess8, wrist_singular, seed_flat
    )


def _choose(
    robot: Robot,
    batch: tuple[int, ...],
    solutions: NDArray[np.float64],
    solvable: NDArray[np.bool_],
    position_error: NDArray[np.float64],
    orientation_error: NDArray[np.float64],
    reach_excess: NDArray[np.float64],
    wrist_singular: NDArray[np.bool_],
    seed: NDArray[np.float64],
) -> IKResult:
    """Pick each pose's solution among its branches (N, 8, 6) and package the result."""
    continuous = np.asarray(robot.continuous)
    if continuous.any():
        # Continuous joints: the 2 pi-equivalent nearest the seed (wrapped if no seed given).
        nearest = seed[:, None, :] + _wrap(solutions - seed[:, None, :])
        solutions = np.where(continuous, nearest, solutions)
    lower, upper = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
    inside = ((solutions > lower) & (solutions < upper)) | continuous
    within = solvable & np.all(inside, axis=-1)
    distance = np.sum((solutions - seed[:, None, :]) ** 2, axis=-1)
    best_within = np.argmin(np.where(within, distance, np.inf), axis=-1)
    over = np.maximum(solutions - upper, 0.0) + np.maximum(lower - solutions, 0.0)
    violation = np.where(solvable, np.sum(np.where(continuous, 0.0, over), axis=-1), np.inf)
    best_outside = np.argmin(violation, axis=-1)
    reachable = np.any(within, axis=-1)
    any_solvable = np.any(solvable, axis=-1)
    branch = np.where(reachable, best_within, np.where(any_solvable, best_outside, -1)).astype(np.int8)
    rows = np.arange(solutions.shape[0])
    joints = np.where(reachable[:, None], solutions[rows, np.maximum(branch, 0)], np.nan)
    status = np.where(
        reachable,
        IKStatus.REACHABLE,
        np.where(
            any_solvable,
            IKStatus.OUTSIDE_LIMITS,
            np.where(wrist_singular, IKStatus.WRIST_SINGULAR, IKStatus.OUT_OF_REACH),
        ),
    ).astype(np.int8)
    return IKResult(
        joints=joints.reshape(batch + (6,)),
        reachable=reachable.reshape(batch),
        status=status.reshape(batch),
        branch=branch.reshape(batch),
        solutions=solutions.reshape(batch + (8, 6)),
        solvable=solvable.reshape(batch + (8,)),
        within_limits=within.reshape(batch + (8,)),
        position_error_mm=position_error.reshape(batch + (8,)),
        orientation_error_deg=orientation_error.reshape(batch + (8,)),
        reach_excess_mm=reach_excess.reshape(batch + (8,)),
        wrist_singular=wrist_singular.reshape(batch),
        limits_rad=robot.limits_rad,
        continuous=robot.continuous,
    )


def solve_one_reference(robot: Robot, T_world_tool: ArrayLike, seed: ArrayLike | None = None) -> IKResult:
    """The batch solver applied to a single pose (tests compare it with the scalar path)."""
    T = validate_poses(T_world_tool)
    seed_arr = None if seed is None else as_finite_array(seed, "seed", (6,))
    return _solve_batch(robot, to_flange_in_base(robot, T), seed_arr)
