"""Conversions between the API's representation and the core's arrays.

Only unit conversion (deg <-> rad) and orientation-representation conversion
through :mod:`hydm_core` helpers: no kinematics here. Every function works on a
whole batch at once (numpy), then turns the arrays into plain Python lists with
NaN mapped to ``None`` explicitly, so a response never carries NaN.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from fastapi.exceptions import RequestValidationError
from numpy.typing import NDArray

from app.core.errors import core_errors
from app.schemas import ORIENTATION_FIELDS, Pose, orientation_choice_error
from hydm_core import (
    BRANCH_LABELS,
    STATUS_CODES,
    IKResult,
    Robot,
    check_rotation,
    euler_zyz_to_matrix,
    make_transform,
    matrix_to_euler_zyz,
    matrix_to_quaternion_wxyz,
    quaternion_wxyz_to_matrix,
)

FRAME_NAMES = ("base", "link1", "link2", "link3", "link4", "link5", "link6", "tool")
_CODES = {int(status): code for status, code in STATUS_CODES.items()}
Loc = tuple[str | int, ...]


# ------------------------------------------------------------------ requests -> arrays
def _rotations(field: str, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Orientations given as ``field`` (k, ...) -> rotation matrices (k, 3, 3); raises core errors."""
    if field == "euler_zyz_deg":
        return euler_zyz_to_matrix(np.radians(values))
    if field == "quaternion_wxyz":
        return quaternion_wxyz_to_matrix(values)
    return check_rotation(values, name="rotation_matrix")


def pose_matrix(pose: Pose, loc: Loc) -> NDArray[np.float64]:
    """One request pose -> ``T_world_tool`` (4, 4) [mm]; a bad rotation is a 422 naming its field."""
    field = pose.orientation_field
    with core_errors((*loc, field)):
        rotation = _rotations(field, np.asarray(getattr(pose, field), dtype=np.float64))
    return make_transform(rotation, np.asarray(pose.position_mm, dtype=np.float64))


def pose_matrices(poses: Sequence[Mapping[str, Any]], loc: Loc) -> NDArray[np.float64]:
    """Request poses (validated ``LeanPose`` dicts) -> ``T_world_tool`` (N, 4, 4) [mm].

    One vectorised conversion per orientation representation. A pose with no or
    several orientations, or a bad rotation, is a 422 naming the pose.
    """
    count = len(poses)
    groups: dict[str, list[int]] = {field: [] for field in ORIENTATION_FIELDS}
    for i, pose in enumerate(poses):
        given = [field for field in ORIENTATION_FIELDS if pose.get(field) is not None]
        if len(given) != 1:
            error = orientation_choice_error(given)
            raise RequestValidationError([{"loc": (*loc, i), "msg": error.message(), "type": error.type}])
        groups[given[0]].append(i)
    rotation = np.empty((count, 3, 3))
    for field, index in groups.items():
        if not index:
            continue
        values = np.array([poses[i][field] for i in index], dtype=np.float64)
        try:
            rotation[index] = _rotations(field, values)
        except Exception:
            # Error path only: find the first offending pose to name it.
            for k, i in enumerate(index):
                with core_errors((*loc, i, field)):
                    _rotations(field, values[k])
            raise
    position = np.array([pose["position_mm"] for pose in poses], dtype=np.float64)
    return make_transform(rotation, position)


# ------------------------------------------------------------------ arrays -> responses
def nullable(array: NDArray[np.float64]) -> list[Any]:
    """``array.tolist()`` with every non-finite entry as ``None``."""
    finite = np.isfinite(array)
    if finite.all():
        return array.tolist()
    out = array.astype(object)
    out[~finite] = None
    return out.tolist()


def transform_out(T: NDArray[np.float64]) -> dict[str, Any]:
    """A fixed (4, 4) transform -> position, z-y-z Euler angles [deg] and matrix."""
    return {
        "position_mm": T[:3, 3].tolist(),
        "euler_zyz_deg": np.degrees(matrix_to_euler_zyz(T[:3, :3])).tolist(),
        "matrix": T.tolist(),
    }


def poses_out(T: NDArray[np.float64]) -> list[dict[str, Any]]:
    """Poses (N, 4, 4) [mm] -> every representation, one dict per pose."""
    rotation = T[:, :3, :3]
    euler = np.degrees(matrix_to_euler_zyz(rotation)).tolist()
    quaternion = matrix_to_quaternion_wxyz(rotation).tolist()
    position = T[:, :3, 3].tolist()
    matrix = T.tolist()
    return [
        {
            "position_mm": p,
            "euler_zyz_deg": e,
            "quaternion_wxyz": q,
            "rotation_matrix": [m[0][:3], m[1][:3], m[2][:3]],
            "matrix": m,
        }
        for p, e, q, m in zip(position, euler, quaternion, matrix, strict=True)
    ]


def frames_out(frames: NDArray[np.float64]) -> list[list[dict[str, Any]]]:
    """Joint frames (N, 8, 4, 4) -> per item, the 8 frames (origin and axes)."""
    origin = frames[..., :3, 3].tolist()
    axes = np.swapaxes(frames[..., :3, :3], -1, -2).tolist()  # (N, 8, axis, xyz)
    return [
        [
            {"name": name, "origin_mm": o, "x_axis": a[0], "y_axis": a[1], "z_axis": a[2]}
            for name, o, a in zip(FRAME_NAMES, item_origin, item_axes, strict=True)
        ]
        for item_origin, item_axes in zip(origin, axes, strict=True)
    ]


def limits_deg_of(robot: Robot) -> list[list[float]]:
    """Joint limits [deg], (6, 2), rounded to 1e-9 deg so 120 reads 120 and not 119.99999999999999."""
    return np.round(np.degrees(robot.limits_rad), 9).tolist()


def require_finite(values: NDArray[np.float64], what: str) -> None:
    """Fail loudly (a 500, logged) rather than send ``null`` where a number must be: a server bug."""
    if not np.isfinite(values).all():
        raise RuntimeError(f"non-finite {what} in a response (a server bug)")


def fk_results(robot: Robot, q_rad: NDArray[np.float64], include_frames: bool) -> list[dict[str, Any]]:
    """FK answers of joints (N, 6) [rad]: one vectorised core call (two with frames)."""
    if include_frames:
        frames = robot.joint_frames(q_rad)
        T = frames[:, 7]
        frame_lists: list[Any] = frames_out(frames)
    else:
        T = robot.fk(q_rad)
        frame_lists = [None] * len(q_rad)
    require_finite(T, "FK pose")
    excess = robot.limit_excess(q_rad)
    outside = np.any(excess != 0.0, axis=-1)
    limits_deg = limits_deg_of(robot)
    results = []
    for i, (pose, frame_list) in enumerate(zip(poses_out(T), frame_lists, strict=True)):
        violations = []
        if outside[i]:
            for j in np.flatnonzero(excess[i]):
                violations.append(
                    {
                        "joint": int(j) + 1,
                        "value_deg": float(np.degrees(q_rad[i, j])),
                        "limits_deg": limits_deg[j],
                        "excess_deg": float(np.degrees(excess[i, j])),
                    }
                )
        results.append({"pose": pose, "frames": frame_list, "within_limits": not outside[i], "violations": violations})
    return results


def ik_results(result: IKResult, all_solutions: bool) -> list[dict[str, Any]]:
    """IK answers of a result of shape (N,) or () (one pose), as a list in input order.

    Only the public attributes of :class:`IKResult` are used, each converted for the
    whole batch at once; the per-item work is building small dicts.
    """
    one = result.shape == ()

    def batched(array: Any) -> NDArray[Any]:
        array = np.asarray(array)
        return array[None] if one else array

    reachable_mask = batched(result.reachable)
    joints_deg = np.degrees(batched(result.joints))
    require_finite(joints_deg[reachable_mask], "IK joints of a reachable pose")
    reachable = reachable_mask.tolist()
    joints = joints_deg.tolist()
    branch = batched(result.branch).tolist()
    status = batched(result.status).tolist()
    branches: list[Any] = [None] * len(reachable)
    if all_solutions:
        solutions = np.degrees(batched(result.solutions))
        solved = np.all(np.isfinite(solutions), axis=-1).tolist()
        solutions_list = solutions.tolist()
        within = batched(result.within_limits).tolist()
        position_error = nullable(batched(result.position_error_mm))
        orientation_error = nullable(batched(result.orientation_error_deg))
        branches = [
            [
                {
                    "index": b,
                    "label": BRANCH_LABELS[b],
                    "joints_deg": solutions_list[i][b] if solved[i][b] else None,
                    "within_limits": within[i][b],
                    "position_error_mm": position_error[i][b],
                    "orientation_error_deg": orientation_error[i][b],
                }
                for b in range(len(BRANCH_LABELS))
            ]
            for i in range(len(reachable))
        ]
    out = []
    for i, ok in enumerate(reachable):
        if ok:
            out.append(
                {
                    "reachable": True,
                    "joints_deg": joints[i],
                    "branch": BRANCH_LABELS[branch[i]],
                    "reason": None,
                    "all_solutions": branches[i],
                }
            )
        else:
            message = result.message(() if one else (i,))
            out.append(
                {
                    "reachable": False,
                    "joints_deg": None,
                    "branch": None,
                    "reason": {"code": _CODES[status[i]], "message": message},
                    "all_solutions": branches[i],
                }
            )
    return out
