"""Scalar fast path of the IK for one pose: the same formulas as ``_ik._solve_batch``.

Written with :mod:`math` on Python floats, since numpy's per-call overhead on
tiny arrays dominates a single solve (~10x slower). Tests check that it agrees
with the batch path on random reachable and unreachable poses.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._ik import (
    REACH_TOLERANCE_MM,
    RESIDUAL_ORIENTATION_DEG,
    RESIDUAL_POSITION_MM,
    SHOULDER_SINGULAR_MM,
    WRIST_SINGULAR_SIN,
    IKResult,
    IKStatus,
)

if TYPE_CHECKING:
    from ._robot import Robot

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_NAN = float("nan")
_SQRT8 = math.sqrt(8.0)


def _wrap(angle: float) -> float:
    return (angle + _PI) % _TWO_PI - _PI


def solve_one(robot: Robot, T: NDArray[np.float64], seed: NDArray[np.float64] | None) -> IKResult:
    """IK of one validated flange pose ``T_base_flange`` (4, 4) [mm]; seed (6,) [rad] or None."""
    L = robot.lengths
    a2, a3, a4, d1, d5, d6 = L.a2_mm, L.a3_mm, L.a4_mm, L.d1_mm, L.d5_mm, L.d6_mm
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz), _ = T.tolist()
    seed_list = (robot.limit_centre_rad if seed is None else seed).tolist()

    wx, wy = px - d6 * ax, py - d6 * ay
    radius = math.hypot(wx, wy)
    if radius < SHOULDER_SINGULAR_MM:
        t1 = seed_list[0]
        c1f, s1f = math.cos(t1), math.sin(t1)
    else:
        t1 = math.atan2(wy, wx)
        c1f, s1f = wx / radius, wy / radius

    solutions: list[list[float]] = []
    solvable: list[bool] = []
    pos_errors: list[float] = []
    ori_errors: list[float] = []
    reach: list[float] = []
    wrist_singular = False
    for shoulder, (c1, s1, theta1) in enumerate(((c1f, s1f, t1), (-c1f, -s1f, _wrap(t1 + _PI)))):
        a1x = ax * c1 + ay * s1
        c5 = -ax * s1 + ay * c1
        p1x = px * c1 + py * s1
        n1y = -nx * s1 + ny * c1
        o1y = -ox * s1 + oy * c1
        n1x = nx * c1 + ny * s1
        o1x = ox * c1 + oy * s1
        s5_abs = math.sqrt(max(0.0, 1.0 - c5 * c5))
        if s5_abs < WRIST_SINGULAR_SIN:
            wrist_singular = True
        for wrist_sign in (-1.0, 1.0):
            if s5_abs < WRIST_SINGULAR_SIN:
                for _ in range(2):
                    solutions.append([_NAN] * 6)
                    solvable.append(False)
                    pos_errors.append(_NAN)
                    ori_errors.append(_NAN)
                    reach.append(_NAN)
                continue
            s5 = wrist_sign * s5_abs
            theta5 = math.atan2(s5, c5)
            c234, s234 = -a1x / s5, -az / s5
            theta234 = math.atan2(s234, c234)
            c6, s6 = n1y / s5, -o1y / s5
            theta6 = math.atan2(s6, c6)
            h6 = math.hypot(c6, s6)
            c6, s6 = c6 / h6, s6 / h6
            c5c6, c5s6 = c5 * c6, c5 * s6
            ori_sq = (
                (c234 * c5c6 + s234 * s6 - n1x) ** 2
                + (-c234 * c5s6 + s234 * c6 - o1x) ** 2
                + (s234 * c5c6 - c234 * s6 - nz) ** 2
                + (-s234 * c5s6 - c234 * c6 - oz) ** 2
                + (s5 * c6 - n1y) ** 2
                + (-s5 * s6 - o1y) ** 2
                + (c234 * s5 + a1x) ** 2
                + (s234 * s5 + az) ** 2
            )
            ori_err = math.degrees(2.0 * math.asin(min(math.sqrt(ori_sq) / _SQRT8, 1.0)))
            m = p1x - a4 * c234 + d5 * s234 - d6 * a1x
            n = pz - d1 - a4 * s234 - d5 * c234 + d6 * s234 * s5
            rho = math.hypot(m, n)
            excess = max(rho - (a2 + a3), abs(a2 - a3) - rho)
            c3 = min(1.0, max(-1.0, (m * m + n * n - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)))
            s3_abs = math.sqrt(1.0 - c3 * c3)
            for elbow_sign in (-1.0, 1.0):
                s3 = elbow_sign * s3_abs
                theta3 = math.atan2(s3, c3)
                k1, k2 = a2 + a3 * c3, a3 * s3
                sin2, cos2 = n * k1 - m * k2, m * k1 + n * k2
                theta2 = math.atan2(sin2, cos2)
                h2 = math.hypot(sin2, cos2)
                c2, s2 = (cos2 / h2, sin2 / h2) if h2 > 0 else (_NAN, _NAN)
                theta4 = _wrap(theta234 - theta2 - theta3)
                c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
                fx = a2 * c2 + a3 * c23 + a4 * c234 - d5 * s234 - d6 * c234 * s5
                fz = a2 * s2 + a3 * s23 + a4 * s234 + d5 * c234 - d6 * s234 * s5 + d1
                pos_err = math.hypot(fx - p1x, fz - pz)
                ok = (
                    excess <= REACH_TOLERANCE_MM
                    and pos_err <= RESIDUAL_POSITION_MM
                    and ori_err <= RESIDUAL_ORIENTATION_DEG
                )
                solutions.append([theta1, theta2, theta3, theta4, theta5, theta6] if ok else [_NAN] * 6)
                solvable.append(ok)
                pos_errors.append(pos_err)
                ori_errors.append(ori_err)
                reach.append(excess)
    return _choose_one(robot, solutions, solvable, pos_errors, ori_errors, reach, wrist_singular, seed_list)


def _choose_one(
    robot: Robot,
    solutions: list[list[float]],
    solvable: list[bool],
    pos_errors: list[float],
    ori_errors: list[float],
    reach: list[float],
    wrist_singular: bool,
    seed: list[float],
) -> IKResult:
    limits = robot.limits_rad.tolist()
    continuous = robot.continuous
    within: list[bool] = []
    best, best_distance = -1, math.inf
    nearest, nearest_violation = -1, math.inf
    for b, q in enumerate(solutions):
        if not solvable[b]:
            within.append(False)
            continue
        for j in range(6):
            if continuous[j]:
                q[j] = seed[j] + _wrap(q[j] - seed[j])
        violation = 0.0
        for j in range(6):
            if not continuous[j]:
                lo, hi = limits[j]
                if not lo < q[j] < hi:
                    violation += max(q[j] - hi, 0.0) + max(lo - q[j], 0.0)
                    violation = max(violation, 1e-300)
        inside = violation == 0.0
        within.append(inside)
        if inside:
            distance = sum((q[j] - seed[j]) ** 2 for j in range(6))
            if distance < best_distance:
                best, best_distance = b, distance
        elif violation < nearest_violation:
            nearest, nearest_violation = b, violation
    if best >= 0:
        status, branch, joints = IKStatus.REACHABLE, best, solutions[best]
    else:
        joints = [_NAN] * 6
        branch = nearest
        if nearest >= 0:
            status = IKStatus.OUTSIDE_LIMITS
        elif wrist_singular:
            status = IKStatus.WRIST_SINGULAR
        else:
            status = IKStatus.OUT_OF_REACH
    return IKResult(
        joints=np.array(joints),
        reachable=np.array(best >= 0),
        status=np.array(status, dtype=np.int8),
        branch=np.array(branch, dtype=np.int8),
        solutions=np.array(solutions),
        solvable=np.array(solvable),
        within_limits=np.array(within),
        position_error_mm=np.array(pos_errors),
        orientation_error_deg=np.array(ori_errors),
        reach_excess_mm=np.array(reach),
        wrist_singular=np.array(wrist_singular),
        limits_rad=robot.limits_rad,
        continuous=continuous,
    )
