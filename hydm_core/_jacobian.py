"""Geometric Jacobian at the TCP and singularity measures.

Joint i turns about the z axis of frame {i} (modified DH), so column i is
``[z_i x (p_tool - o_i); z_i]`` with ``z_i``, ``o_i`` the axis and origin of frame
{i} in the world frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._fk import joint_frames

if TYPE_CHECKING:
    from ._robot import Robot

NEAR_SINGULAR_SIGMA = 0.02
"""Smallest singular value of the scaled Jacobian below which a pose is near singular [-]."""


class Manipulability(NamedTuple):
    """Singularity measures of the length-scaled Jacobian ``diag(1/L,1/L,1/L,1,1,1) J``.

    ``L = a2 + a3`` [mm] makes both halves dimensionless, so the measures mean the
    same for any arm size.

    Attributes:
        yoshikawa: ``sqrt(det(J_s J_s^T)) = |det J_s|`` [-], (...).
        min_singular_value: smallest singular value of ``J_s`` [-], (...).
        condition_number: ``sigma_max / sigma_min`` [-], (...) (inf at a singularity).
        near_singular: ``min_singular_value < NEAR_SINGULAR_SIGMA``, (...).
    """

    yoshikawa: NDArray[np.float64]
    min_singular_value: NDArray[np.float64]
    condition_number: NDArray[np.float64]
    near_singular: NDArray[np.bool_]


def geometric_jacobian(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """``J`` (..., 6, 6) at joints ``q`` (..., 6) [rad]: rows v [mm/rad] then omega [rad/rad], world frame."""
    frames = joint_frames(robot, q)
    z = frames[..., 1:7, :3, 2]  # (..., 6, 3) joint axes
    origins = frames[..., 1:7, :3, 3]
    tool = frames[..., 7, None, :3, 3]
    linear = np.cross(z, tool - origins)
    return np.concatenate([np.swapaxes(linear, -1, -2), np.swapaxes(z, -1, -2)], axis=-2)


def manipulability(robot: Robot, q: ArrayLike) -> Manipulability:
    """Singularity measures at joints ``q`` (..., 6) [rad]; see :class:`Manipulability`."""
    J = geometric_jacobian(robot, q)
    scale = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    scale[:3] = 1.0 / (robot.lengths.a2_mm + robot.lengths.a3_mm)
    sigma = np.linalg.svd(J * scale[:, None], compute_uv=False)
    smallest, largest = sigma[..., -1], sigma[..., 0]
    # At an exact singularity the SVD returns sigma_min at rounding level (~1e-19), not 0: below
    # 6 eps sigma_max the matrix is singular to working precision, and the condition number is inf.
    regular = smallest > 6.0 * np.finfo(np.float64).eps * largest
    condition = np.where(regular, largest / np.where(regular, smallest, 1.0), np.inf)
    return Manipulability(
        yoshikawa=np.prod(sigma, axis=-1),
        min_singular_value=smallest,
        condition_number=condition,
        near_singular=smallest < NEAR_SINGULAR_SIGMA,
    )
