"""The rules of saving poses and computing plan trajectories, shared by the REST API and the viewer.

Both front ends write the same store (``docs/plans.md``), so they must apply the
same rules; this module is the one place they live:

* :func:`solve_pose` -- a pose is saved only when reachable; IK (nearest a seed)
  picks the joints stored with it; Euler angles given are stored verbatim.
* :func:`save_pose` -- :func:`solve_pose` then :meth:`Store.create_pose` (name
  uniqueness and field checks are the store's).
* :func:`plan_trajectory_of` -- a stored plan and its poses turned into
  :class:`hydm_core.PlanStep` values (each pose with its saved joints) and
  sampled by :func:`hydm_core.plan_trajectory`.
* :func:`refusal_info` -- what a refused plan reports (step, pose, point, reason).

Used by ``app/api/routes/poses.py``, ``app/api/routes/plans.py`` and
``app/viewer/plans.py``. No web or GUI code here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from app.store import PlanRecord, PoseRecord, Store
from hydm_core import (
    PlanStep,
    Robot,
    Trajectory,
    TrajectoryError,
    TrajectoryOptions,
    euler_zyz_to_matrix,
    make_transform,
    matrix_to_euler_zyz,
    plan_trajectory,
)


class UnreachablePoseError(ValueError):
    """A pose cannot be saved: IK finds no within-limits solution.

    Attributes:
        code: the IK's reason code (``IKResult.code()``: ``out_of_reach``, ``wrist_singular``, ``outside_limits``).
        reason: the IK's explanation (``IKResult.message()``).
    """

    def __init__(self, code: str, reason: str) -> None:
        super().__init__(f"cannot save an unreachable pose: {reason}")
        self.code = code
        self.reason = reason


class EmptyPlanError(ValueError):
    """A plan without steps has no trajectory."""

    def __init__(self, plan_id: int) -> None:
        super().__init__(f"plan {plan_id} has no steps")
        self.plan_id = plan_id


@dataclass(frozen=True)
class SolvedPose:
    """The stored fields of a pose to save: position [mm], z-y-z Euler angles [deg], IK joints [deg]."""

    position_mm: list[float]
    euler_zyz_deg: list[float]
    joints_deg: list[float]

    def fields(self) -> dict[str, list[float]]:
        """Keyword arguments of :meth:`Store.create_pose` / :meth:`Store.update_pose`."""
        return {"position_mm": self.position_mm, "euler_zyz_deg": self.euler_zyz_deg, "joints_deg": self.joints_deg}


def solve_pose(
    robot: Robot,
    T_world_tool: ArrayLike,
    seed_rad: ArrayLike | None = None,
    euler_zyz_deg: Sequence[float] | None = None,
) -> SolvedPose:
    """Solve IK for a pose to save (nearest ``seed_rad``; ``None``: the robot's default seed).

    ``euler_zyz_deg``, when the caller gave the orientation as Euler angles, is
    stored verbatim; otherwise the z-y-z angles of the rotation are stored.
    Raises :class:`UnreachablePoseError` when no within-limits solution exists.
    """
    T = np.asarray(T_world_tool, dtype=np.float64)
    seed = None if seed_rad is None else np.asarray(seed_rad, dtype=np.float64)
    result = robot.ik(T, seed=seed)
    if not bool(result.reachable):
        raise UnreachablePoseError(result.code(), result.message())
    euler = list(euler_zyz_deg) if euler_zyz_deg is not None else np.degrees(matrix_to_euler_zyz(T[:3, :3])).tolist()
    return SolvedPose(T[:3, 3].tolist(), [float(v) for v in euler], np.degrees(result.joints).tolist())


def save_pose(
    store: Store,
    robot: Robot,
    name: str,
    position_mm: Sequence[float],
    euler_zyz_deg: Sequence[float],
    seed_rad: ArrayLike | None = None,
    note: str = "",
) -> PoseRecord:
    """Save a named pose given as position [mm] and z-y-z Euler angles [deg], with its IK joints.

    Raises :class:`UnreachablePoseError`, and the store's errors
    (:class:`app.store.DuplicateNameError`, :class:`app.store.InvalidRecordError`).
    """
    T = make_transform(
        euler_zyz_to_matrix(np.radians(np.asarray(euler_zyz_deg, dtype=np.float64))),
        np.asarray(position_mm, dtype=np.float64),
    )
    solved = solve_pose(robot, T, seed_rad, euler_zyz_deg)
    return store.create_pose(name, note=note, **solved.fields())


def core_steps(plan: PlanRecord, poses: Sequence[PoseRecord]) -> list[PlanStep]:
    """The plan's steps as the core's :class:`PlanStep` values (each pose with its saved joints)."""
    steps = []
    for step, pose in zip(plan.steps, poses, strict=True):
        T = make_transform(euler_zyz_to_matrix(np.radians(pose.euler_zyz_deg)), np.asarray(pose.position_mm))
        steps.append(
            PlanStep(
                T,
                step.motion,  # type: ignore[arg-type]
                joints_rad=np.radians(pose.joints_deg),
                speed=1.0 if step.speed is None else step.speed,
                tcp_speed_mm_s=step.tcp_speed_mm_s,
            )
        )
    return steps


def plan_trajectory_of(
    robot: Robot,
    plan: PlanRecord,
    poses: Sequence[PoseRecord],
    options: TrajectoryOptions | None = None,
    start_joints_rad: NDArray[np.float64] | None = None,
) -> Trajectory:
    """The trajectory of a stored plan (``poses`` from :meth:`Store.get_plan_with_poses`).

    Raises :class:`EmptyPlanError`, :class:`hydm_core.TrajectoryError` (refused), and
    :class:`hydm_core.HydmError` for bad start joints.
    """
    if not plan.steps:
        raise EmptyPlanError(plan.id)
    return plan_trajectory(robot, core_steps(plan, poses), start_joints_rad=start_joints_rad, options=options)


def refusal_info(exc: TrajectoryError, plan: PlanRecord) -> dict[str, Any]:
    """What a refused plan reports: the API's ``refusal`` member, also shown by the viewer."""
    step = plan.steps[exc.step]
    position = exc.position_mm
    euler = exc.euler_zyz_deg
    return {
        "step": exc.step,
        "pose_id": step.pose_id,
        "pose_name": step.pose_name,
        "point": exc.point,
        "reason": exc.reason,
        "message": exc.detail,
        "position_mm": None if position is None else list(position),
        "euler_zyz_deg": None if euler is None else list(euler),
    }
