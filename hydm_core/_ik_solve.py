"""Entry point of the IK: argument checks, then the scalar or the batch path."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._errors import InvalidInputError
from ._ik import ALL_BRANCHES, Branches, IKResult
from ._ik_batch import solve_batch
from ._ik_scalar import solve_one
from ._rotations import as_finite_array

if TYPE_CHECKING:
    from ._robot import Robot


def _as_array(value: object) -> np.ndarray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"T_world_tool: not an array of numbers ({exc})") from None


def solve_ik(
    robot: Robot, T_world_tool: ArrayLike, seed: ArrayLike | None = None, branches: Branches = "feasible"
) -> IKResult:
    """IK of poses ``T_world_tool`` (..., 4, 4) [mm]; see :class:`IKResult`.

    Args:
        robot: the arm.
        T_world_tool: target TCP poses in the world frame, (..., 4, 4) [mm].
        seed: joints [rad] broadcastable to (..., 6); the chosen solution is the
            within-limits branch nearest to it, and each continuous joint takes the
            2 pi-equivalent nearest to it. Default: the centre of the limits.
        branches: ``"feasible"`` (default) or ``"all"``; see the module docstring.

    Raises:
        InvalidInputError: wrong shape, non-finite values, bottom row not [0 0 0 1],
            unknown ``branches``.
        NotARotationError: a rotation block is not orthonormal with det +1.
    """
    if branches not in ("feasible", "all"):
        raise InvalidInputError(f"branches: expected 'feasible' or 'all', got {branches!r}")
    plan = ALL_BRANCHES if branches == "all" else robot.feasible_branches
    seed_arr = None if seed is None else as_finite_array(seed, "seed", (6,))
    if seed_arr is None or seed_arr.shape == (6,):
        T = T_world_tool if isinstance(T_world_tool, np.ndarray) else _as_array(T_world_tool)
        if T.shape == (4, 4):
            return solve_one(robot, T, seed_arr, plan)
    return solve_batch(robot, T_world_tool, seed_arr, plan)


def solve_one_reference(
    robot: Robot, T_world_tool: ArrayLike, seed: ArrayLike | None = None, branches: Branches = "feasible"
) -> IKResult:
    """The vectorised batch path applied to a single pose (tests compare it with the scalar path)."""
    plan = ALL_BRANCHES if branches == "all" else robot.feasible_branches
    seed_arr = None if seed is None else as_finite_array(seed, "seed", (6,))
    return solve_batch(robot, T_world_tool, seed_arr, plan)
