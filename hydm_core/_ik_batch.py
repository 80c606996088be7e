"""Vectorised IK of a batch of poses (the formulas of ``_ik``'s module docstring).

The flattened batch is solved in chunks of :data:`CHUNK_POSES` poses so the
temporaries stay in the CPU cache; within a chunk every step is one numpy
operation over all poses and branches (no Python loop per pose).

Array axes after the pose axis ``n``: shoulder ``S`` (front, back; or the one
selected per pose), wrist ``W`` (signs of sin theta5), elbow ``E`` (signs of
sin theta3). ``K = S * W * E`` branches are computed per pose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._ik import (
    ALL_BRANCHES,
    REACH_TOLERANCE_MM,
    RESIDUAL_ORIENTATION_DEG,
    RESIDUAL_POSITION_MM,
    SHOULDER_SINGULAR_MM,
    WRIST_SINGULAR_SIN,
    BranchPlan,
    BranchTable,
    IKResult,
    IKStatus,
    to_flange_in_base,
    validate_poses,
)
from ._ik_scalar import solve_flange
from ._rotations import as_finite_array
from ._rotations import wrap_to_pi as wrap

if TYPE_CHECKING:
    from ._robot import Robot

CHUNK_POSES = 4096
"""Poses solved per vectorised step: large enough to amortise numpy's per-call cost,
small enough for the temporaries to stay in cache."""
_INV_SQRT8 = 1.0 / np.sqrt(8.0)


class _Outputs:
    """Result arrays of ``count`` flattened poses, filled chunk by chunk.

    Per-branch data is kept compact: ``k`` columns per pose, the plan's branches
    (see :class:`_ik.BranchTable`).
    """

    _COLUMNS = ("solutions", "solvable", "within", "position_error", "orientation_error", "reach_excess")

    def __init__(self, count: int, plan: BranchPlan) -> None:
        self.plan = plan
        k = (1 if plan.select_shoulder else 2) * len(plan.wrist_signs) * len(plan.elbow_signs)
        self.joints = np.empty((count, 6))
        self.reachable = np.empty(count, dtype=bool)
        self.status = np.empty(count, dtype=np.int8)
        self.branch = np.empty(count, dtype=np.int8)
        self.chosen_position_error = np.empty(count)
        self.chosen_orientation_error = np.empty(count)
        self.wrist_singular = np.empty(count, dtype=bool)
        self.index = None if plan.is_all else np.empty((count, k), dtype=np.int8)
        self.columns = {
            "solutions": np.empty((count, k, 6)),
            "solvable": np.empty((count, k), dtype=bool),
            "within": np.empty((count, k), dtype=bool),
            "position_error": np.empty((count, k)),
            "orientation_error": np.empty((count, k)),
            "reach_excess": np.empty((count, k)),
        }
        self.full_rows: list[NDArray[np.intp]] = []
        self.full: list[dict[str, NDArray]] = []

    _EAGER = ("joints", "reachable", "status", "branch", "chosen_position_error", "chosen_orientation_error",
              "wrist_singular")  # fmt: skip

    def take(self, rows: NDArray[np.intp], other: _Outputs) -> None:
        """Overwrite ``rows`` with ``other``'s poses, solved on all 8 branches."""
        for name in self._EAGER:
            getattr(self, name)[rows] = getattr(other, name)
        self.full_rows.append(rows)
        self.full.append(other.columns)

    def take_result(self, row: int, result: IKResult) -> None:
        """Overwrite ``row`` with a single-pose result computed on all 8 branches."""
        for name, value in (
            ("joints", result.joints),
            ("reachable", result.reachable),
            ("status", result.status),
            ("branch", result.branch),
            ("chosen_position_error", result.chosen_position_error_mm),
            ("chosen_orientation_error", result.chosen_orientation_error_deg),
            ("wrist_singular", result.wrist_singular),
        ):
            getattr(self, name)[row] = value
        self.full_rows.append(np.array([row]))
        self.full.append({name: result.table.expand(name)[None] for name in self._COLUMNS})

    def result(self, robot: Robot, batch: tuple[int, ...]) -> IKResult:
        if self.full_rows:
            full_rows = np.concatenate(self.full_rows)
            full = {name: np.concatenate([f[name] for f in self.full]) for name in self._COLUMNS}
        else:
            full_rows, full = np.zeros(0, dtype=np.intp), {}
        return IKResult(
            joints=self.joints.reshape((*batch, 6)),
            reachable=self.reachable.reshape(batch),
            status=self.status.reshape(batch),
            branch=self.branch.reshape(batch),
            chosen_position_error_mm=self.chosen_position_error.reshape(batch),
            chosen_orientation_error_deg=self.chosen_orientation_error.reshape(batch),
            wrist_singular=self.wrist_singular.reshape(batch),
            table=BranchTable(batch, self.index, self.columns, full_rows, full),
            limits_rad=robot.limits_rad,
            continuous=robot.continuous,
        )


def solve_batch(robot: Robot, T_world_tool: ArrayLike, seed: NDArray[np.float64] | None, plan: BranchPlan) -> IKResult:
    """IK of poses (..., 4, 4) [mm] with seeds broadcastable to (..., 6) [rad]; see ``_ik.solve_ik``."""
    T = as_finite_array(T_world_tool, "T_world_tool", (4, 4))
    batch = T.shape[:-2]
    flat = T.reshape(-1, 4, 4)
    count = flat.shape[0]
    if seed is None:
        seeds = np.broadcast_to(robot.limit_centre_rad, (count, 6))
    else:
        try:
            seeds = np.broadcast_to(seed, (*batch, 6)).reshape(-1, 6)
        except ValueError:
            from ._errors import InvalidInputError

            raise InvalidInputError(f"seed: shape {seed.shape} does not broadcast to {(*batch, 6)}") from None
    out = _Outputs(count, plan)
    for start in range(0, count, CHUNK_POSES):
        stop = min(start + CHUNK_POSES, count)
        poses = to_flange_in_base(robot, validate_poses(flat[start:stop], offset=start, batch=batch))
        _solve_into(robot, poses, seeds[start:stop], plan, out, slice(start, stop))
        wrist_centre = poses[:, :2, 3] - robot.lengths.d6_mm * poses[:, :2, 2]
        for i in np.flatnonzero(np.hypot(wrist_centre[:, 0], wrist_centre[:, 1]) < SHOULDER_SINGULAR_MM):
            # Wrist centre on the z0 axis, theta1 free: the scalar path's search (rare, see there).
            chosen = solve_flange(robot, poses[i].tolist(), seeds[start + i].tolist(), ALL_BRANCHES)
            out.take_result(start + int(i), chosen)
        if not plan.is_all:
            lost = np.flatnonzero(~out.reachable[start:stop])
            if lost.size:  # exact status and explanation: solve these again on all 8 branches
                again = _Outputs(lost.size, ALL_BRANCHES)
                _solve_into(robot, poses[lost], seeds[start:stop][lost], ALL_BRANCHES, again, slice(None))
                out.take(lost + start, again)
    return out.result(robot, batch)


def _solve_into(
    robot: Robot, T: NDArray[np.float64], seed: NDArray[np.float64], plan: BranchPlan, out: _Outputs, rows: slice
) -> None:
    """The ``plan``'s branches of ``n`` validated flange poses (n, 4, 4), written into ``out[rows]``."""
    L = robot.lengths
    a2, a3, a4, d1, d5, d6 = L.a2_mm, L.a3_mm, L.a4_mm, L.d1_mm, L.d5_mm, L.d6_mm
    nx, ny, nz = T[:, 0, 0, None], T[:, 1, 0, None], T[:, 2, 0, None]
    ox, oy, oz = T[:, 0, 1, None], T[:, 1, 1, None], T[:, 2, 1, None]
    ax, ay, az = T[:, 0, 2, None], T[:, 1, 2, None], T[:, 2, 2, None]
    px, py, pz = T[:, 0, 3, None], T[:, 1, 3, None], T[:, 2, 3, None]

    # theta1 (Eqs. 12-13 via atan2): the wrist centre O5 = p - d6 a lies in the arm plane.
    wx, wy = px - d6 * ax, py - d6 * ay  # (n, 1)
    radius = np.sqrt(wx * wx + wy * wy)  # sqrt of squares: faster than hypot, values are O(1e4) mm
    shoulder_free = radius < SHOULDER_SINGULAR_MM
    theta1_front = np.arctan2(wy, wx)
    if shoulder_free.any():  # O5 on the z0 axis: theta1 is free, take the seed's
        theta1_front = np.where(shoulder_free, seed[:, :1], theta1_front)
        c1, s1 = np.cos(theta1_front), np.sin(theta1_front)
    else:
        c1, s1 = wx / radius, wy / radius
    theta1_back = np.where(theta1_front >= 0.0, theta1_front - np.pi, theta1_front + np.pi)
    if plan.select_shoulder:  # the one of front/back inside the theta1 limits, (n, 1)
        lower, upper = robot.limits_rad[0]
        front = (theta1_front > lower) & (theta1_front < upper)
        sign = np.where(front, 1.0, -1.0)
        c1, s1 = c1 * sign, s1 * sign
        theta1 = np.where(front, theta1_front, theta1_back)
        shoulder_bit = np.where(front, 0, 1)
    else:  # (n, 2): front, back
        c1, s1 = c1 * np.array([1.0, -1.0]), s1 * np.array([1.0, -1.0])
        theta1 = np.concatenate([theta1_front, theta1_back], axis=1)
        shoulder_bit = np.array([[0, 1]])

    # The target seen from frame {1} (Eq. 3), (n, S).
    a1x = ax * c1 + ay * s1
    c5 = ay * c1 - ax * s1  # Eq. (9)
    p1x = px * c1 + py * s1
    n1x, n1y = nx * c1 + ny * s1, ny * c1 - nx * s1
    o1x, o1y = ox * c1 + oy * s1, oy * c1 - ox * s1

    # How far the wrist centre lies beyond any reach of the shoulder point (0, 0, d1), (n, 1):
    # the reach diagnostic where a singular wrist leaves m, n undefined.
    wz = pz - d6 * az - d1
    bound_excess = np.sqrt(radius * radius + wz * wz) - (a2 + a3 + np.hypot(a4, d5))

    # theta5 of the plan's signs (Eq. 14 keeps only the negative one), (n, S, W).
    wrist_signs = np.array(plan.wrist_signs)
    # |sin theta5| from the other two components of the unit vector a in {1}: accurate near
    # the wrist singularity, where sqrt(1 - c5^2) cancels catastrophically.
    s5_abs = np.sqrt(a1x * a1x + az * az)
    singular = s5_abs < WRIST_SINGULAR_SIN
    out.wrist_singular[rows] = singular[:, 0]
    s5 = np.where(singular, np.nan, s5_abs)[:, :, None] * wrist_signs
    c5 = c5[:, :, None]
    theta5 = np.arctan2(s5, c5)
    inv_s5 = 1.0 / s5
    a1x, az3 = a1x[:, :, None], az[:, :, None]
    c234, s234 = -a1x * inv_s5, -az3 * inv_s5  # Eqs. (15)-(16)
    theta234 = np.arctan2(s234, c234)
    # theta6 from column 1 of Eq. (4) given theta234 and theta5, instead of dividing Eq. (11) by
    # s5: s6 = s234 n_x - c234 n_z and c6 = c5 (c234 n_x + s234 n_z) + s5 n_y (all in {1}).
    # The errors of theta234 and theta6 then cancel in the product, even close to the singularity.
    n1y, o1y, n1x = n1y[:, :, None], o1y[:, :, None], n1x[:, :, None]
    nz3 = nz[:, :, None]
    s6 = s234 * n1x - c234 * nz3
    c6 = c5 * (c234 * n1x + s234 * nz3) + s5 * n1y
    theta6 = np.arctan2(s6, c6)

    # Orientation residual: Eq. (4) on these sines and cosines against the target, (n, S, W).
    inv_h6 = 1.0 / np.sqrt(c6 * c6 + s6 * s6)
    c6, s6 = c6 * inv_h6, s6 * inv_h6
    c5c6, c5s6 = c5 * c6, c5 * s6
    o1x = o1x[:, :, None]
    ori_sq = np.square(c234 * c5c6 + s234 * s6 - n1x)
    ori_sq += np.square(s234 * c6 - c234 * c5s6 - o1x)
    ori_sq += np.square(s234 * c5c6 - c234 * s6 - nz3)
    ori_sq += np.square(s234 * c5s6 + c234 * c6 + oz[:, :, None])
    ori_sq += np.square(s5 * c6 - n1y)
    ori_sq += np.square(s5 * s6 + o1y)
    ori_sq += np.square(c234 * s5 + a1x)
    ori_sq += np.square(s234 * s5 + az3)
    ori_err = np.degrees(2.0 * np.arcsin(np.minimum(np.sqrt(ori_sq) * _INV_SQRT8, 1.0)))

    # Eqs. (17)-(21): the planar two-link problem; theta3 of the plan's signs (Eq. 22 keeps < 0).
    p1x = p1x[:, :, None]
    m = p1x - a4 * c234 + d5 * s234 - d6 * a1x
    n = (pz[:, :, None] - d1 - d6 * az3) - a4 * s234 - d5 * c234
    rho_sq = m * m + n * n
    rho = np.sqrt(rho_sq)
    reach_excess = np.maximum(rho - (a2 + a3), abs(a2 - a3) - rho)
    if singular.any():
        reach_excess = np.where(np.isnan(reach_excess), bound_excess[:, :, None], reach_excess)
    c3 = np.clip((rho_sq - (a2 * a2 + a3 * a3)) * (0.5 / (a2 * a3)), -1.0, 1.0)
    elbow_signs = np.array(plan.elbow_signs)
    s3 = np.sqrt(1.0 - c3 * c3)[..., None] * elbow_signs  # (n, S, W, E)
    c3 = c3[..., None]
    theta3 = np.arctan2(s3, c3)
    k1, k2 = a2 + a3 * c3, a3 * s3
    m, n = m[..., None], n[..., None]
    sin2, cos2 = n * k1 - m * k2, m * k1 + n * k2  # Eqs. (23)-(24) solved for s2, c2
    theta2 = np.arctan2(sin2, cos2)
    theta4 = wrap(theta234[..., None] - theta2 - theta3)

    # Position residual: closed-form FK (Eqs. 1, 4) on these sines and cosines, (n, S, W, E).
    inv_h2 = 1.0 / np.sqrt(sin2 * sin2 + cos2 * cos2)
    c2, s2 = cos2 * inv_h2, sin2 * inv_h2
    c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
    c234, s234, s5e = c234[..., None], s234[..., None], s5[..., None]
    fx = a2 * c2 + a3 * c23 + (a4 * c234 - d5 * s234 - d6 * c234 * s5e - p1x[..., None])
    fz = a2 * s2 + a3 * s23 + (a4 * s234 + d5 * c234 - d6 * s234 * s5e + d1 - pz[:, :, None, None])
    pos_err = np.sqrt(fx * fx + fz * fz)  # the y residual in {1} is zero by the choice of theta1

    n_poses = T.shape[0]
    shape = pos_err.shape
    k = shape[1] * shape[2] * shape[3]
    solutions = np.empty((*shape, 6))
    solutions[..., 0] = theta1[:, :, None, None]
    solutions[..., 1] = theta2
    solutions[..., 2] = theta3
    solutions[..., 3] = theta4
    solutions[..., 4] = theta5[..., None]
    solutions[..., 5] = theta6[..., None]
    solutions = solutions.reshape(n_poses, k, 6)
    ori_err = np.broadcast_to(ori_err[..., None], shape).reshape(n_poses, k)
    reach_excess = np.broadcast_to(reach_excess[..., None], shape).reshape(n_poses, k)
    pos_err = pos_err.reshape(n_poses, k)
    solvable = (reach_excess <= REACH_TOLERANCE_MM) & (pos_err <= RESIDUAL_POSITION_MM)
    solvable &= ori_err <= RESIDUAL_ORIENTATION_DEG
    solutions[~solvable] = np.nan
    within, best, reachable = _choose(robot, solutions, solvable, seed)

    columns = out.columns
    columns["solutions"][rows] = solutions
    columns["solvable"][rows] = solvable
    columns["within"][rows] = within
    columns["position_error"][rows] = pos_err
    columns["orientation_error"][rows] = ori_err
    columns["reach_excess"][rows] = reach_excess
    if out.index is None:  # all 8 branches, already in label order
        index = None
        branch = best
    else:  # the label index of each computed branch
        bits = 4 * shoulder_bit[:, :, None, None] + 2 * (wrist_signs > 0)[:, None] + (elbow_signs > 0)
        index = np.broadcast_to(bits, shape).reshape(n_poses, k)
        out.index[rows] = index
        branch = index[:, 0] if k == 1 else np.take_along_axis(index, best[:, None], axis=1)[:, 0]

    if k == 1:
        picked, pos_best, ori_best = solutions[:, 0], pos_err[:, 0], ori_err[:, 0]
    else:
        picked = np.take_along_axis(solutions, best[:, None, None], axis=1)[:, 0]
        pos_best = np.take_along_axis(pos_err, best[:, None], axis=1)[:, 0]
        ori_best = np.take_along_axis(ori_err, best[:, None], axis=1)[:, 0]
    out.joints[rows] = np.where(reachable[:, None], picked, np.nan)
    out.chosen_position_error[rows] = np.where(reachable, pos_best, np.nan)
    out.chosen_orientation_error[rows] = np.where(reachable, ori_best, np.nan)
    out.reachable[rows] = reachable
    out.branch[rows] = branch  # unreachable rows: fixed below (all) or re-solved by the caller (feasible)
    status = np.full(n_poses, IKStatus.REACHABLE, dtype=np.int8)
    if not reachable.all():
        lost = ~reachable
        any_solvable = solvable[lost].any(axis=1)
        status[lost] = np.where(
            any_solvable,
            IKStatus.OUTSIDE_LIMITS,
            np.where(
                out.wrist_singular[rows][lost] & (bound_excess[lost, 0] <= REACH_TOLERANCE_MM),
                IKStatus.WRIST_SINGULAR,
                IKStatus.OUT_OF_REACH,
            ),
        )
        if index is None:  # the nearest-to-feasible branch explains an unreachable pose
            lower, upper = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
            q = solutions[lost]
            over = np.maximum(q - upper, 0.0) + np.maximum(lower - q, 0.0)
            violation = np.sum(np.where(np.asarray(robot.continuous), 0.0, over), axis=-1)
            nearest = np.argmin(np.where(solvable[lost], violation, np.inf), axis=1)
            branch_out = out.branch[rows]
            branch_out[lost] = np.where(any_solvable, nearest, -1)
    out.status[rows] = status


def _choose(
    robot: Robot, solutions: NDArray[np.float64], solvable: NDArray[np.bool_], seed: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.bool_]]:
    """Within-limits flags (n, K), the branch nearest the seed (n,), reachable (n,).

    Continuous joints of ``solutions`` (n, K, 6) are moved in place to the
    2 pi-equivalent nearest the seed.
    """
    lower, upper = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
    within = solvable.copy()
    distance = np.zeros(solvable.shape)
    for j in range(6):
        q = solutions[:, :, j]
        if robot.continuous[j]:
            q[...] = seed[:, j, None] + wrap(q - seed[:, j, None])
        else:
            within &= (q > lower[j]) & (q < upper[j])
        distance += np.square(q - seed[:, j, None])
    best = np.argmin(np.where(within, distance, np.inf), axis=1)
    return within, best, np.asarray(within.any(axis=1))
