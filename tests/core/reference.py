"""Independent reference kinematics for the core's tests.

Written from the definitions only (modified/Craig DH as in the HydM paper's Table 1,
elementary rotations), never from the core's closed forms:

    T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)

Units: radians and millimetres. Deliberately slow and plain (a Python loop of 4x4
products) so that it is easy to read and check by eye.
"""

from __future__ import annotations

import math

import numpy as np

HALF_PI = math.pi / 2

# Table 1 of the HydM paper: (a_{i-1} [mm] name, alpha_{i-1} [rad], d_i [mm] name).
TABLE_1 = (
    (None, 0.0, "d1_mm"),
    (None, HALF_PI, None),
    ("a2_mm", 0.0, None),
    ("a3_mm", 0.0, None),
    ("a4_mm", -HALF_PI, "d5_mm"),
    (None, -HALF_PI, "d6_mm"),
)


def rot_x4(angle: float) -> np.ndarray:
    """Homogeneous rotation about x by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=float)


def rot_y4(angle: float) -> np.ndarray:
    """Homogeneous rotation about y by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]], dtype=float)


def rot_z4(angle: float) -> np.ndarray:
    """Homogeneous rotation about z by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)


def trans4(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Homogeneous translation [mm]."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_rows(lengths) -> list[tuple[float, float, float]]:
    """Table 1 as ``(a_{i-1} [mm], alpha_{i-1} [rad], d_i [mm])`` for a ``LinkLengths``-like object."""
    rows = []
    for a_name, alpha, d_name in TABLE_1:
        a = 0.0 if a_name is None else float(getattr(lengths, a_name))
        d = 0.0 if d_name is None else float(getattr(lengths, d_name))
        rows.append((a, alpha, d))
    return rows


def link_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """One modified-DH link: ``RotX(alpha) TransX(a) RotZ(theta) TransZ(d)``."""
    return rot_x4(alpha) @ trans4(x=a) @ rot_z4(theta) @ trans4(z=d)


def reference_frames(lengths, q, T_world_base=None, T_flange_tool=None) -> list[np.ndarray]:
    """World poses of {0}, {1}, ..., {6} and the tool for one joint vector ``q`` (6,) [rad]."""
    T = np.eye(4) if T_world_base is None else np.array(T_world_base, dtype=float)
    frames = [T]
    for (a, alpha, d), theta in zip(dh_rows(lengths), q, strict=True):
        T = T @ link_transform(a, alpha, d, float(theta))
        frames.append(T)
    tool = np.eye(4) if T_flange_tool is None else np.array(T_flange_tool, dtype=float)
    frames.append(T @ tool)
    return frames


def reference_fk(lengths, q, T_world_base=None, T_flange_tool=None) -> np.ndarray:
    """``T_world_tool`` (4, 4) [mm] of one joint vector ``q`` (6,) [rad] by the generic chain product."""
    return reference_frames(lengths, q, T_world_base, T_flange_tool)[-1]


def reference_fk_many(lengths, q, T_world_base=None, T_flange_tool=None) -> np.ndarray:
    """``reference_fk`` over joint vectors of any batch shape (..., 6) -> (..., 4, 4)."""
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, 6)
    out = np.array([reference_fk(lengths, row, T_world_base, T_flange_tool) for row in flat])
    return out.reshape(q.shape[:-1] + (4, 4))


def rotation_from_axis_angle(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula: ``I + sin(a) K + (1 - cos(a)) K^2`` for the unit ``axis``."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of ``R_a^T R_b`` from its skew part and trace (robust for small angles)."""
    D = np.asarray(R_a).T @ np.asarray(R_b)
    skew = np.array([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]) / 2.0
    return math.atan2(float(np.linalg.norm(skew)), (float(np.trace(D)) - 1.0) / 2.0)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation from a random axis and angle (Rodrigues)."""
    axis = rng.normal(size=3)
    angle = rng.uniform(0.0, math.pi)
    return rotation_from_axis_angle(axis, angle)


def joint_error(a, b, continuous=(False,) * 5 + (True,)) -> float:
    """Largest joint difference [rad], continuous joints compared modulo 2 pi."""
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    wrapped = (diff + math.pi) % (2 * math.pi) - math.pi
    diff = np.where(np.asarray(continuous), wrapped, diff)
    return float(np.max(np.abs(diff)))
