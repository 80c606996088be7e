"""Closed-form inverse kinematics, every branch (paper §3.3, made robust).

The derivation is the paper's (Eqs. 5-11 on ``1T6``), with these departures, each
for robustness (see ``docs/paper-notes.md``):

* every angle comes from ``atan2`` of a sine and cosine pair, never from
  ``arctan``/``arccos``/``arcsin``, so no quadrant or precision is lost;
* all 8 branches are enumerable: theta1 and theta1 + pi ("front"/"back"),
  theta3 of either sign ("elbow-"/"elbow+"), theta5 of either sign ("wrist-"/"wrist+");
* theta6 comes from ``atan2`` of column 1 of Eq. (4) given theta234 and theta5
  (``s6 = s234 n_x - c234 n_z``, ``c6 = c5 (c234 n_x + s234 n_z) + s5 n_y`` in {1}),
  which replaces Eq. (35)'s ``arccos`` and the sign rule of Eq. (36) and stays
  accurate near the wrist singularity;
* |sin theta5| comes from ``hypot(a . x1, a_z)``, not ``sqrt(1 - c5^2)``, which
  cancels catastrophically near the wrist singularity;
* theta4 = theta234 - theta2 - theta3, with theta234 from Eqs. (15)-(16), instead
  of Eqs. (29)-(34) (same result, fewer operations, no ``arcsin`` branch loss);
* at the reach boundary a cosine of theta3 a hair past +-1 (within
  ``REACH_TOLERANCE_MM`` of the boundary) is clipped, not turned into NaN;
* with the wrist centre on the z0 axis Eq. (12) is 0 = 0: theta1 is searched
  outward from the seed's for the first within-limits solution (``_ik_scalar``);
* unreachable poses get a reason: out of reach (checked first, so a far target
  with a singular orientation is "out of reach"), wrist singular, or outside the
  limits (which joint, by how much).

Branch index ``b = 4 * shoulder + 2 * wrist + elbow`` (each bit 0 for the first
name), labels in :data:`BRANCH_LABELS`. The paper's single branch is
``front/elbow-/wrist-`` whenever its theta1 = arctan(...) lands on the front side.

Which branches are computed (``branches``):

* ``"all"``: every branch of every pose.
* ``"feasible"`` (default): only the branches whose joint signs the limits allow
  (with the paper's limits theta3 < 0 and theta5 < 0, so elbow- and wrist-; and of
  front/back only the one whose theta1 lies inside a theta1 range narrower than
  pi). Any other branch is outside the limits by construction, so the chosen
  solution is the same as with ``"all"``. A pose that none of these reaches is
  solved again on all 8 branches, so its status and explanation are exact.
  ``IKResult.enumerated`` tells which branches were computed.

Units: poses (..., 4, 4) [mm], joints [rad], residuals [mm] and [deg].
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._errors import InvalidInputError, NotARotationError
from ._rotations import ROTATION_TOLERANCE, as_finite_array, invert_transform, rotation_deviation

if TYPE_CHECKING:
    from ._robot import Robot

REACH_TOLERANCE_MM = 1e-6
"""A wrist centre this close beyond the elbow's reach is treated as on the boundary [mm]."""
WRIST_SINGULAR_SIN = 1e-7
"""``|sin theta5|`` below this is the wrist singularity (axes 4 and 6 aligned) [-]."""
SHOULDER_SINGULAR_MM = 1e-9
"""Wrist centre this close to the z0 axis: theta1 is free, searched from the seed's [mm]."""
RESIDUAL_POSITION_MM = 1e-4
"""A branch whose FK misses the target by more than this is not a solution [mm]."""
RESIDUAL_ORIENTATION_DEG = 1e-4
"""A branch whose FK misses the target orientation by more than this is not a solution [deg]."""
_BOTTOM_ROW_TOLERANCE = 1e-9
_BOTTOM_ROW = np.array([0.0, 0.0, 0.0, 1.0])

BRANCH_LABELS: tuple[str, ...] = tuple(
    f"{shoulder}/elbow{elbow}/wrist{wrist}"
    for shoulder in ("front", "back")
    for wrist in ("-", "+")
    for elbow in ("-", "+")
)
"""Label of each branch index (see the module docstring)."""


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


class BranchTable:
    """Per-branch IK data of a flattened batch of ``N`` poses, stored compactly.

    A partial plan computes ``K`` branches per pose; their label indices are in
    ``index`` (N, K) (``None`` when K = 8 in label order). Rows re-solved on all 8
    branches (``full_rows``, (M,)) carry full tables in ``full`` (name -> (M, 8, ...)).
    :meth:`expand` builds the (N, 8, ...) view that :class:`IKResult` exposes, so a
    caller that only needs the chosen solutions never pays for it.
    """

    _EMPTY: ClassVar[dict[str, float | bool]] = {
        "solutions": np.nan,
        "solvable": False,
        "within": False,
        "position_error": np.nan,
        "orientation_error": np.nan,
        "reach_excess": np.nan,
    }
    _NO_ROWS: ClassVar[NDArray[np.intp]] = np.zeros(0, dtype=np.intp)

    def __init__(
        self,
        batch: tuple[int, ...],
        index: NDArray[np.int8] | None,
        columns: dict[str, NDArray],
        full_rows: NDArray[np.intp] | None = None,
        full: dict[str, NDArray] | None = None,
    ) -> None:
        self.batch = batch
        self.index = index
        self.columns = columns
        self.full_rows = self._NO_ROWS if full_rows is None else full_rows
        self.full = {} if full is None else full
        self._pending: tuple[list[tuple], list[bool], bool] | None = None

    @classmethod
    def of_one_pose(cls, branches: list[tuple], within: list[bool], complete: bool) -> BranchTable:
        """Table of one pose from the scalar path's ``(index, joints, solvable, pos, ori, reach)`` tuples.

        The numpy columns are built on first use: a caller that reads only the
        chosen solution does not pay for them.
        """
        table = cls((), None, {})
        table._pending = (branches, within, complete)
        return table

    def _materialise(self) -> None:
        assert self._pending is not None
        branches, within, complete = self._pending
        self._pending = None
        if complete:
            branches = sorted(branches, key=lambda b: b[0])
        else:
            self.index = np.array([[b[0] for b in branches]], dtype=np.int8)
        self.columns = {
            "solutions": np.array([[b[1] for b in branches]]),
            "solvable": np.array([[b[2] for b in branches]]),
            "within": np.array([[within[b[0]] for b in branches]]),
            "position_error": np.array([[b[3] for b in branches]]),
            "orientation_error": np.array([[b[4] for b in branches]]),
            "reach_excess": np.array([[b[5] for b in branches]]),
        }

    def expand(self, name: str) -> NDArray:
        """Column ``name`` for all 8 branches, shape ``B + (8, ...)``; ``"enumerated"`` is derived."""
        if self._pending is not None:
            self._materialise()
        values = self.columns["solvable" if name == "enumerated" else name]
        count, tail = values.shape[0], values.shape[2:]
        if name == "enumerated":
            full = np.zeros((count, 8), dtype=bool)
            if self.index is None:
                full[:] = True
            else:
                full[np.arange(count)[:, None], self.index] = True
        elif self.index is None:  # the columns themselves, unless rows are about to be overwritten
            full = values.copy() if self.full_rows.size else values
        else:
            full = np.full((count, 8, *tail), self._EMPTY[name], dtype=values.dtype)
            full[np.arange(count)[:, None], self.index] = values
        if self.full_rows.size:
            full[self.full_rows] = True if name == "enumerated" else self.full[name]
        return full.reshape((*self.batch, 8, *tail))


@dataclass(frozen=True, eq=False)
class IKResult:
    """The IK of a batch of poses: the chosen solution, and every computed branch.

    Shapes: ``B`` is the batch shape of the poses (``()`` for one pose).

    Attributes:
        joints: chosen solution [rad], ``B + (6,)``; NaN where unreachable.
        reachable: ``B``; a within-limits solution exists.
        status: ``B`` int8, an :class:`IKStatus` value.
        branch: ``B`` int8, index of the chosen branch, or for an unreachable pose
            the branch nearest to feasible (least limit excess), -1 if none solves.
        chosen_position_error_mm: FK residual of the chosen solution [mm], ``B`` (NaN if unreachable).
        chosen_orientation_error_deg: FK residual of the chosen solution [deg], ``B`` (NaN if unreachable).
        wrist_singular: ``B``; ``|sin theta5| < WRIST_SINGULAR_SIN``.
        limits_rad: the robot's limits (6, 2), kept to explain violations.
        continuous: the robot's continuous-joint flags.

    Per-branch properties, ``B + (8, ...)``, built on first access (see
    :class:`BranchTable`): ``solutions`` [rad] (NaN where a branch has no solution
    or was not computed), ``solvable``, ``within_limits``,
    ``position_error_mm``, ``orientation_error_deg`` (FK residuals [mm], [deg]),
    ``reach_excess_mm`` (how far the wrist centre lies outside the elbow's reach
    annulus [mm], <= 0 inside) and ``enumerated`` (the branch was computed; always
    true with ``branches="all"``).

    The residuals come from the closed-form FK (Eq. 1) evaluated on each branch's
    sines and cosines; they certify the branch to rounding and expose clipping at
    the reach boundary.
    """

    joints: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    status: NDArray[np.int8]
    branch: NDArray[np.int8]
    chosen_position_error_mm: NDArray[np.float64]
    chosen_orientation_error_deg: NDArray[np.float64]
    wrist_singular: NDArray[np.bool_]
    table: BranchTable
    limits_rad: NDArray[np.float64]
    continuous: tuple[bool, ...]

    @cached_property
    def solutions(self) -> NDArray[np.float64]:
        """Every branch's joints [rad], ``B + (8, 6)``; NaN where none (or not computed)."""
        return self.table.expand("solutions")

    @cached_property
    def solvable(self) -> NDArray[np.bool_]:
        """``B + (8,)``: the branch solves the pose (reach and residuals within tolerance)."""
        return self.table.expand("solvable")

    @cached_property
    def within_limits(self) -> NDArray[np.bool_]:
        """``B + (8,)``: the branch solves the pose inside the joint limits."""
        return self.table.expand("within")

    @cached_property
    def position_error_mm(self) -> NDArray[np.float64]:
        """FK position residual of each branch [mm], ``B + (8,)``."""
        return self.table.expand("position_error")

    @cached_property
    def orientation_error_deg(self) -> NDArray[np.float64]:
        """FK orientation residual of each branch [deg], ``B + (8,)``."""
        return self.table.expand("orientation_error")

    @cached_property
    def reach_excess_mm(self) -> NDArray[np.float64]:
        """How far the wrist centre lies outside the elbow's reach annulus [mm], ``B + (8,)``."""
        return self.table.expand("reach_excess")

    @cached_property
    def enumerated(self) -> NDArray[np.bool_]:
        """``B + (8,)``: the branch was computed."""
        return self.table.expand("enumerated")

    labels = BRANCH_LABELS

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape ``B``."""
        return self.reachable.shape

    def limit_excess(self) -> NDArray[np.float64]:
        """Per branch and joint, how far outside its limits [rad], ``B + (8, 6)`` (0 inside, NaN unsolved)."""
        return limit_excess(self.solutions, self.limits_rad, self.continuous)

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
            beyond = float(np.nanmin(self.reach_excess_mm[index]))
            return f"out of reach: the wrist centre is {beyond:.1f} mm outside the arm's reach for this posture"
        excess = limit_excess(self.solutions[(*index, branch)], self.limits_rad, self.continuous)
        parts = []
        for j in np.flatnonzero(excess != 0.0):
            lo, hi = np.degrees(self.limits_rad[j])
            value = _fmt_deg(np.degrees(self.solutions[(*index, branch, j)]))
            amount = abs(float(np.degrees(excess[j])))
            side, limit = ("upper", hi) if excess[j] > 0 else ("lower", lo)
            name = f"joint {j + 1} (theta{j + 1}) = {value} deg"
            if amount < 0.005:
                parts.append(f"{name} is on its {side} limit {limit:g} deg (limits are open intervals)")
            else:
                above = "above" if side == "upper" else "below"
                parts.append(f"{name} is {amount:.2f} deg {above} the {side} limit {limit:g} deg")
        return f"reachable only outside the joint limits; nearest branch {BRANCH_LABELS[branch]}: " + "; ".join(parts)


def limit_excess(q: ArrayLike, limits_rad: NDArray[np.float64], continuous: tuple[bool, ...]) -> NDArray[np.float64]:
    """How far each joint is outside its open limit interval [rad], (..., 6) -> (..., 6).

    Positive above the upper limit, negative below the lower one, 0 inside, NaN
    where ``q`` is NaN; a value exactly on a limit counts as outside by the
    smallest positive float. Continuous joints are never outside.
    """
    q = np.asarray(q, dtype=np.float64)
    lower, upper = limits_rad[:, 0], limits_rad[:, 1]
    tiny = np.finfo(np.float64).tiny
    excess = np.where(q >= upper, np.maximum(q - upper, tiny), np.where(q <= lower, np.minimum(q - lower, -tiny), 0.0))
    excess = np.where(np.asarray(continuous), 0.0, excess)
    return np.where(np.isnan(q), np.nan, excess)


def _fmt_deg(value: float) -> str:
    """An angle [deg] to two decimals, never "-0.00"."""
    return f"{round(float(value), 2) + 0.0:.2f}"


def validate_poses(T: ArrayLike, name: str = "T_world_tool", offset: int = 0, batch: tuple[int, ...] | None = None):
    """Check rigid transforms (..., 4, 4): finite, proper rotation, bottom row [0 0 0 1].

    Returns ``T`` as a float64 array. ``offset`` and ``batch`` let a caller that
    validates a flat chunk of a larger batch report the index in that batch.

    Raises:
        InvalidInputError: wrong shape, non-finite entries, bad bottom row.
        NotARotationError: a rotation block is not orthonormal with det +1 within
            ``ROTATION_TOLERANCE``; the message gives the batch index and the deviation.
    """
    T = as_finite_array(T, name, (4, 4))
    batch = T.shape[:-2] if batch is None else batch

    def where(flat_index: int) -> str:
        if not batch:
            return ""
        index = tuple(int(i) for i in np.unravel_index(offset + flat_index, batch))
        return f" at batch index {index}"

    flat = T.reshape(-1, 4, 4)
    bottom = flat[:, 3, :]
    if not (bottom == _BOTTOM_ROW).all():  # exact rows are the norm: check the tolerance only if needed
        bad_bottom = np.any(np.abs(bottom - _BOTTOM_ROW) > _BOTTOM_ROW_TOLERANCE, axis=-1)
    else:
        bad_bottom = np.zeros(0, dtype=bool)
    if bad_bottom.any():
        raise InvalidInputError(f"{name}{where(int(np.argmax(bad_bottom)))}: bottom row must be [0, 0, 0, 1]")
    deviation = rotation_deviation(flat[:, :3, :3])
    bad = deviation > ROTATION_TOLERANCE
    if bad.any():
        i = int(np.argmax(bad))
        worst = float(deviation[i])
        if np.isinf(worst):
            raise NotARotationError(f"{name}{where(i)}: rotation determinant is not +1 (a reflection?)", worst)
        raise NotARotationError(
            f"{name}{where(i)}: rotation not orthonormal, max |R^T R - I| = {worst:.3g} "
            f"(tolerance {ROTATION_TOLERANCE:g})",
            worst,
        )
    return T


def to_flange_in_base(robot: Robot, T_world_tool: NDArray[np.float64]) -> NDArray[np.float64]:
    """``T_base_flange = T_world_base^-1 T_world_tool T_flange_tool^-1`` (skipping identities)."""
    T = T_world_tool
    if not robot.base_is_identity:
        T = invert_transform(robot.T_world_base) @ T
    if not robot.tool_is_identity:
        T = T @ invert_transform(robot.T_flange_tool)
    return T


Branches = Literal["feasible", "all"]


@dataclass(frozen=True)
class BranchPlan:
    """Which branch signs to compute; see the module docstring.

    Attributes:
        select_shoulder: compute only the front/back branch whose theta1 lies inside
            the theta1 limits (possible when that range is narrower than pi).
        wrist_signs: signs of sin(theta5) to compute, subset of (-1, +1).
        elbow_signs: signs of sin(theta3) to compute, subset of (-1, +1).
    """

    select_shoulder: bool
    wrist_signs: tuple[float, ...]
    elbow_signs: tuple[float, ...]

    @property
    def is_all(self) -> bool:
        """Whether this plan computes all 8 branches."""
        return not self.select_shoulder and len(self.wrist_signs) == 2 and len(self.elbow_signs) == 2


ALL_BRANCHES = BranchPlan(False, (-1.0, 1.0), (-1.0, 1.0))


def feasible_branch_plan(robot: Robot) -> BranchPlan:
    """The branches whose joint signs can lie inside ``robot``'s limits."""

    def signs(joint: int) -> tuple[float, ...]:
        lower, upper = robot.limits_rad[joint]
        if robot.continuous[joint]:
            return (-1.0, 1.0)
        return tuple(s for s, ok in ((-1.0, lower < 0.0), (1.0, upper > 0.0)) if ok)

    lower1, upper1 = robot.limits_rad[0]
    narrow = not robot.continuous[0] and upper1 - lower1 <= np.pi
    return BranchPlan(select_shoulder=bool(narrow), wrist_signs=signs(4), elbow_signs=signs(2))


def solve_one_reference(
    robot: Robot, T_world_tool: ArrayLike, seed: ArrayLike | None = None, branches: str = "feasible"
):
    """The vectorised batch path on one pose (tests compare it with the scalar path); see ``_ik_solve``."""
    from ._ik_solve import solve_one_reference as batch_path_on_one_pose

    return batch_path_on_one_pose(robot, T_world_tool, seed, branches)  # type: ignore[arg-type]
