"""The paper's §3.5 verification: random joints inside the limits -> FK -> IK -> compare.

Besides the paper's comparison of joints it reports the FK residual of the chosen
solution and the agreement of the paper's printed solver (``_ik_paper``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._errors import InvalidInputError
from ._rotations import wrap_to_pi

if TYPE_CHECKING:
    from ._robot import Robot

JOINT_TOLERANCE_RAD = 1e-9
"""A sample fails when the IK misses its joints by more than this [rad]."""


@dataclass(frozen=True)
class VerificationReport:
    """Figures of one verification run. Angles [rad] / [deg], lengths [mm], time [s]."""

    samples: int
    seed: int
    failures: int
    unreachable: int
    max_joint_error_rad: float
    mean_joint_error_rad: float
    max_position_residual_mm: float
    max_orientation_residual_deg: float
    paper_solver_max_joint_error_rad: float
    paper_solver_failures: int
    elapsed_s: float

    @property
    def poses_per_s(self) -> float:
        """FK + IK throughput [poses/s] (the paper-solver comparison is not timed)."""
        return self.samples / self.elapsed_s if self.elapsed_s > 0 else float("inf")

    def as_text(self) -> str:
        """The report as the CLI prints it."""
        return "\n".join(
            [
                f"samples                      {self.samples}",
                f"seed                         {self.seed}",
                f"failures                     {self.failures}",
                f"unreachable                  {self.unreachable}",
                f"max joint error              {self.max_joint_error_rad:.3e} rad",
                f"mean joint error             {self.mean_joint_error_rad:.3e} rad",
                f"max position residual        {self.max_position_residual_mm:.3e} mm",
                f"max orientation residual     {self.max_orientation_residual_deg:.3e} deg",
                f"paper solver max joint error {self.paper_solver_max_joint_error_rad:.3e} rad",
                f"paper solver failures        {self.paper_solver_failures}",
                f"elapsed (FK + IK)            {self.elapsed_s:.3f} s",
                f"throughput                   {self.poses_per_s:,.0f} poses/s",
            ]
        )


def sample_joints(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` joint vectors uniform inside the limits [rad], (count, 6)."""
    lower, upper = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
    return rng.uniform(lower, upper, size=(count, 6))


def verify(robot: Robot, samples: int, seed: int = 0, chunk: int = 100_000) -> VerificationReport:
    """Run the §3.5 check on ``samples`` random joint vectors (processed in chunks).

    A sample fails when its IK is unreachable or misses the sampled joints by more
    than :data:`JOINT_TOLERANCE_RAD` (continuous joints compared modulo 2 pi).

    Raises:
        InvalidInputError: ``samples`` < 1 or ``chunk`` < 1.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InvalidInputError(f"samples: expected an integer >= 1, got {samples!r}")
    if chunk < 1:
        raise InvalidInputError(f"chunk: expected an integer >= 1, got {chunk!r}")
    rng = np.random.default_rng(seed)
    continuous = np.asarray(robot.continuous)
    failures = unreachable = 0
    max_err = sum_err = max_pos = max_ori = max_paper = 0.0
    paper_failures = 0
    elapsed = 0.0
    done = 0
    while done < samples:
        n = min(chunk, samples - done)
        q = sample_joints(robot, n, rng)
        start = time.perf_counter()
        T = robot.fk(q)
        result = robot.ik(T)
        elapsed += time.perf_counter() - start
        diff = result.joints - q
        diff = np.where(continuous, wrap_to_pi(diff), diff)
        err = np.max(np.abs(diff), axis=-1)
        bad = ~result.reachable | ~(err <= JOINT_TOLERANCE_RAD)
        failures += int(np.count_nonzero(bad))
        unreachable += int(np.count_nonzero(~result.reachable))
        ok = result.reachable
        if ok.any():
            max_err = max(max_err, float(np.max(err[ok])))
            sum_err += float(np.sum(err[ok]))
            chosen = result.branch[ok].astype(np.intp)
            rows = np.arange(chosen.size)
            max_pos = max(max_pos, float(np.max(result.position_error_mm[ok][rows, chosen])))
            max_ori = max(max_ori, float(np.max(result.orientation_error_deg[ok][rows, chosen])))
        paper_diff = robot.ik_paper(T) - q
        paper_diff = np.abs(np.where(continuous, wrap_to_pi(paper_diff), paper_diff))
        finite = np.all(np.isfinite(paper_diff), axis=-1)
        paper_failures += int(np.count_nonzero(~finite))
        if finite.any():
            max_paper = max(max_paper, float(np.max(paper_diff[finite])))
        done += n
    reachable_count = samples - unreachable
    return VerificationReport(
        samples=samples,
        seed=seed,
        failures=failures,
        unreachable=unreachable,
        max_joint_error_rad=max_err,
        mean_joint_error_rad=sum_err / reachable_count if reachable_count else float("nan"),
        max_position_residual_mm=max_pos,
        max_orientation_residual_deg=max_ori,
        paper_solver_max_joint_error_rad=max_paper,
        paper_solver_failures=paper_failures,
        elapsed_s=elapsed,
    )
