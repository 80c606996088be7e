"""Scalar fast path of the IK for one pose: the formulas of ``_ik_batch`` on Python floats.

numpy's per-call overhead on tiny arrays would dominate a single solve (the API
and the viewer solve one pose per request), so this path uses :mod:`math` and
builds arrays only for the result. Tests check it agrees with the batch path on
random reachable and unreachable poses.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._errors import InvalidInputError, NotARotationError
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
from ._rotations import ROTATION_TOLERANCE

if TYPE_CHECKING:
    from ._robot import Robot

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_NAN = float("nan")
_INV_SQRT8 = 1.0 / math.sqrt(8.0)
_NAN_ROW = (_NAN,) * 6


_INV_TWO_PI = 1.0 / _TWO_PI


def _wrap(angle: float) -> float:
    """Wrap to [-pi, pi): the very operations of ``_ik_batch.wrap``, so ties round alike."""
    return angle - _TWO_PI * math.floor((angle + _PI) * _INV_TWO_PI)


def _check(rows: list[list[float]]) -> None:
    """Validate one pose given as nested lists; on any problem defer to the batch validator's message."""
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz), bottom = rows
    ok = all(map(math.isfinite, (nx, ox, ax, px, ny, oy, ay, py, nz, oz, az, pz))) and bottom == [0.0, 0.0, 0.0, 1.0]
    if ok:
        deviation = max(
            abs(nx * nx + ny * ny + nz * nz - 1.0),
            abs(ox * ox + oy * oy + oz * oz - 1.0),
            abs(ax * ax + ay * ay + az * az - 1.0),
            abs(nx * ox + ny * oy + nz * oz),
            abs(nx * ax + ny * ay + nz * az),
            abs(ox * ax + oy * ay + oz * az),
        )
        det = ax * (ny * oz - nz * oy) + ay * (nz * ox - nx * oz) + az * (nx * oy - ny * ox)
        ok = deviation <= ROTATION_TOLERANCE and det > 0
    if not ok:
        validate_poses(np.array(rows))  # raises with the precise message
        raise NotARotationError("T_world_tool: not a proper rigid transform", math.inf)  # pragma: no cover


def solve_one(robot: Robot, T: NDArray[np.float64], seed: NDArray[np.float64] | None, plan: BranchPlan) -> IKResult:
    """IK of one pose ``T_world_tool`` (4, 4) [mm]; seed (6,) [rad] or None; see ``_ik_solve.solve_ik``."""
    if T.dtype != np.float64:
        if T.dtype.kind not in "iuf":
            raise InvalidInputError(f"T_world_tool: expected real numbers, got an array of dtype {T.dtype}")
        T = T.astype(np.float64)
    _check(T.tolist())
    if not (robot.base_is_identity and robot.tool_is_identity):
        T = to_flange_in_base(robot, T)
    return solve_flange(robot, T.tolist(), robot.limit_centre_list if seed is None else seed.tolist(), plan)


def solve_flange(robot: Robot, rows: list[list[float]], seed: list[float], plan: BranchPlan) -> IKResult:
    """IK of one validated flange pose ``T_base_flange`` given as nested lists [mm]; seed [rad]."""
    d6 = robot.lengths.d6_mm
    (_, _, ax, px), (_, _, ay, py), _, _ = rows
    if math.hypot(px - d6 * ax, py - d6 * ay) < SHOULDER_SINGULAR_MM:
        return _solve_free_shoulder(robot, rows, seed, plan)
    result = _choose(robot, _branches(robot, rows, seed, plan), seed, plan)
    if result is None:  # nothing reachable among the feasible branches: explain on all 8
        result = _choose(robot, _branches(robot, rows, seed, ALL_BRANCHES), seed, ALL_BRANCHES)
        assert result is not None
    return result


FREE_SHOULDER_STEP_RAD = math.radians(0.5)
"""Step of the theta1 search when the wrist centre lies on the z0 axis [rad]."""


def _solve_free_shoulder(robot: Robot, rows: list[list[float]], seed: list[float], plan: BranchPlan) -> IKResult:
    """Wrist centre on the z0 axis: every theta1 keeps it in the arm plane (Eq. 12 is 0 = 0).

    Which theta1 values reach the pose then depends on the offsets a4, d5 (through
    theta234). Search theta1 outward from the seed's in steps of
    :data:`FREE_SHOULDER_STEP_RAD` and keep the first that gives a within-limits
    solution; if none does, explain the seed's theta1 on all 8 branches. A rare
    case (the wrist centre within ``SHOULDER_SINGULAR_MM`` of the axis), so a
    Python loop is fine here.
    """
    steps = int(math.pi / FREE_SHOULDER_STEP_RAD)
    for k in range(steps + 1):
        for sign in (1.0, -1.0) if k else (1.0,):
            theta1 = seed[0] + sign * k * FREE_SHOULDER_STEP_RAD
            result = _choose(robot, _branches(robot, rows, seed, ALL_BRANCHES, theta1), seed, ALL_BRANCHES)
            if result is not None and bool(result.reachable):
                return result
    result = _choose(robot, _branches(robot, rows, seed, ALL_BRANCHES, seed[0]), seed, ALL_BRANCHES)
    assert result is not None
    return result


# One computed branch: (index, joints, solvable, position error, orientation error, reach excess)
_Branch = tuple[int, list[float], bool, float, float, float]


def _branches(
    robot: Robot, rows: list[list[float]], seed: list[float], plan: BranchPlan, theta1: float | None = None
) -> tuple[list[_Branch], bool, float]:
    """The plan's branches; theta1 is forced when given. Also: wrist singular, wrist-centre reach bound excess."""
    L = robot.lengths
    a2, a3, a4, d1, d5, d6 = L.a2_mm, L.a3_mm, L.a4_mm, L.d1_mm, L.d5_mm, L.d6_mm
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz), _ = rows

    wx, wy = px - d6 * ax, py - d6 * ay
    # How far the wrist centre lies beyond any reach of the shoulder (used when the wrist is singular).
    bound_excess = math.sqrt(wx * wx + wy * wy + (pz - d6 * az - d1) ** 2) - (a2 + a3 + math.hypot(a4, d5))
    radius = math.sqrt(wx * wx + wy * wy)
    if theta1 is not None or radius < SHOULDER_SINGULAR_MM:
        t1 = seed[0] if theta1 is None else theta1
        c1f, s1f = math.cos(t1), math.sin(t1)
    else:
        t1 = math.atan2(wy, wx)
        c1f, s1f = wx / radius, wy / radius
    t1_back = t1 - _PI if t1 >= 0.0 else t1 + _PI
    shoulders = [(0, c1f, s1f, t1), (1, -c1f, -s1f, t1_back)]
    if plan.select_shoulder:
        lower, upper = robot.limits_list[0]
        shoulders = [shoulders[0] if lower < t1 < upper else shoulders[1]]

    out: list[_Branch] = []
    wrist_singular = False
    for shoulder_bit, c1, s1, theta1 in shoulders:
        a1x = ax * c1 + ay * s1
        c5 = ay * c1 - ax * s1
        p1x = px * c1 + py * s1
        n1x, n1y = nx * c1 + ny * s1, ny * c1 - nx * s1
        o1x, o1y = ox * c1 + oy * s1, oy * c1 - ox * s1
        s5_abs = math.sqrt(a1x * a1x + az * az)  # accurate near the singularity, unlike sqrt(1 - c5^2)
        for wrist_sign in plan.wrist_signs:
            base = 4 * shoulder_bit + (2 if wrist_sign > 0 else 0)
            if s5_abs < WRIST_SINGULAR_SIN:
                wrist_singular = True
                for elbow_sign in plan.elbow_signs:
                    out.append((base + (elbow_sign > 0), list(_NAN_ROW), False, _NAN, _NAN, bound_excess))
                continue
            s5 = wrist_sign * s5_abs
            theta5 = math.atan2(s5, c5)
            inv_s5 = 1.0 / s5  # the batch path's very operations, so both round alike
            c234, s234 = -a1x * inv_s5, -az * inv_s5
            theta234 = math.atan2(s234, c234)
            s6 = s234 * n1x - c234 * nz  # column 1 of Eq. (4); see _ik_batch
            c6 = c5 * (c234 * n1x + s234 * nz) + s5 * n1y
            theta6 = math.atan2(s6, c6)
            inv_h6 = 1.0 / math.sqrt(c6 * c6 + s6 * s6)
            c6, s6 = c6 * inv_h6, s6 * inv_h6
            c5c6, c5s6 = c5 * c6, c5 * s6
            ori_sq = (
                (c234 * c5c6 + s234 * s6 - n1x) ** 2
                + (s234 * c6 - c234 * c5s6 - o1x) ** 2
                + (s234 * c5c6 - c234 * s6 - nz) ** 2
                + (s234 * c5s6 + c234 * c6 + oz) ** 2
                + (s5 * c6 - n1y) ** 2
                + (s5 * s6 + o1y) ** 2
                + (c234 * s5 + a1x) ** 2
                + (s234 * s5 + az) ** 2
            )
            ori_err = math.degrees(2.0 * math.asin(min(math.sqrt(ori_sq) * _INV_SQRT8, 1.0)))
            m = p1x - a4 * c234 + d5 * s234 - d6 * a1x
            n = (pz - d1 - d6 * az) - a4 * s234 - d5 * c234
            rho_sq = m * m + n * n
            rho = math.sqrt(rho_sq)
            excess = max(rho - (a2 + a3), abs(a2 - a3) - rho)
            c3 = min(1.0, max(-1.0, (rho_sq - (a2 * a2 + a3 * a3)) * (0.5 / (a2 * a3))))
            s3_abs = math.sqrt(1.0 - c3 * c3)
            reach_ok = excess <= REACH_TOLERANCE_MM and ori_err <= RESIDUAL_ORIENTATION_DEG
            for elbow_sign in plan.elbow_signs:
                s3 = elbow_sign * s3_abs
                theta3 = math.atan2(s3, c3)
                k1, k2 = a2 + a3 * c3, a3 * s3
                sin2, cos2 = n * k1 - m * k2, m * k1 + n * k2
                theta2 = math.atan2(sin2, cos2)
                theta4 = _wrap(theta234 - theta2 - theta3)
                h2_sq = sin2 * sin2 + cos2 * cos2
                if h2_sq > 0.0:
                    inv_h2 = 1.0 / math.sqrt(h2_sq)
                    c2, s2 = cos2 * inv_h2, sin2 * inv_h2
                    c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
                    fx = a2 * c2 + a3 * c23 + (a4 * c234 - d5 * s234 - d6 * c234 * s5 - p1x)
                    fz = a2 * s2 + a3 * s23 + (a4 * s234 + d5 * c234 - d6 * s234 * s5 + d1 - pz)
                    pos_err = math.sqrt(fx * fx + fz * fz)
                else:
                    pos_err = _NAN
                ok = reach_ok and pos_err <= RESIDUAL_POSITION_MM
                joints = [theta1, theta2, theta3, theta4, theta5, theta6] if ok else list(_NAN_ROW)
                out.append((base + (elbow_sign > 0), joints, ok, pos_err, ori_err, excess))
    return out, wrist_singular, bound_excess


def _choose(
    robot: Robot, computed: tuple[list[_Branch], bool, float], seed: list[float], plan: BranchPlan
) -> IKResult | None:
    """Package the result, or None when the plan is partial and no branch is within limits."""
    branches, wrist_singular, bound_excess = computed
    limits = robot.limits_list
    continuous = robot.continuous
    within = [False] * 8
    best, best_distance = -1, math.inf
    nearest, nearest_violation = -1, math.inf
    for index, q, ok, _, _, _ in branches:
        if not ok:
            continue
        violation = 0.0
        distance = 0.0
        for j in range(6):
            if continuous[j]:
                q[j] = seed[j] + _wrap(q[j] - seed[j])
            else:
                lower, upper = limits[j]
                if not lower < q[j] < upper:
                    violation += max(q[j] - upper, 0.0) + max(lower - q[j], 0.0) + 1e-300
            distance += (q[j] - seed[j]) ** 2
        if violation == 0.0:
            within[index] = True
            if distance < best_distance:
                best, best_distance = index, distance
        elif violation < nearest_violation:
            nearest, nearest_violation = index, violation
    if best < 0 and not plan.is_all:
        return None
    if best >= 0:
        status, branch = IKStatus.REACHABLE, best
        chosen = next(b for b in branches if b[0] == best)
        joints, pos_best, ori_best = chosen[1], chosen[3], chosen[4]
    else:
        branch, joints, pos_best, ori_best = nearest, list(_NAN_ROW), _NAN, _NAN
        if nearest >= 0:
            status = IKStatus.OUTSIDE_LIMITS
        elif wrist_singular and bound_excess <= REACH_TOLERANCE_MM:
            status = IKStatus.WRIST_SINGULAR
        else:
            status = IKStatus.OUT_OF_REACH
    return IKResult(
        joints=np.array(joints),
        reachable=np.array(best >= 0),
        status=np.array(status, dtype=np.int8),
        branch=np.array(branch, dtype=np.int8),
        chosen_position_error_mm=np.array(pos_best),
        chosen_orientation_error_deg=np.array(ori_best),
        wrist_singular=np.array(wrist_singular),
        table=BranchTable.of_one_pose(branches, within, plan.is_all),
        limits_rad=robot.limits_rad,
        continuous=continuous,
    )
