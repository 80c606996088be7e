"""HydM's closed-form IK beside general numerical solvers, on the same random in-limit targets.

Peers (optional extra: ``pip install -e '.[peers]'``):

* Robotics Toolbox for Python (``roboticstoolbox-python``): ``DHRobot`` of ``RevoluteMDH``
  links built from the same modified DH table, solved with ``ik_LM`` (its C++
  Levenberg-Marquardt, with random restarts and joint limits on);
* ikpy: a chain read from the URDF that ``hydm_core.robot_to_urdf`` writes for this
  robot, solved with ``inverse_kinematics_frame`` (full pose, scipy least squares).

Targets: FK of joints drawn uniformly inside the joint limits (a 2 % margin), so
every target has an exact in-limit solution. Every solver starts from the same
seed, the centre of the joint limits (HydM's own default). A solve succeeds when
OUR forward kinematics of the returned joints is within 0.1 mm and 0.01 deg of the
target; "in limits" additionally requires the joints inside the limits. Times are
wall-clock per solve, measured around each call (HydM's batch: the one call
divided by the number of targets).

    python bench/compare_peers.py             # 2000 targets, every solver (about a minute: ikpy is slow)
    python bench/compare_peers.py --n 500 --ikpy-n 100
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydm_core import Robot, robot_to_urdf, rotation_angle_between  # noqa: E402

POSITION_TOLERANCE_MM = 0.1
ORIENTATION_TOLERANCE_DEG = 0.01
MM_PER_M = 1000.0


@dataclass(frozen=True)
class Row:
    solver: str
    targets: int
    success: float
    in_limits: float
    median_us: float
    p99_us: float


def targets(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(joints [rad] (n, 6), T_world_tool [mm] (n, 4, 4)) inside the limits."""
    rng = np.random.default_rng(seed)
    lower, upper = robot.limits_rad.T
    margin = 0.02 * (upper - lower)
    q = rng.uniform(lower + margin, upper - margin, size=(n, 6))
    return q, robot.fk(q)


def judge(robot: Robot, T_target: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per solve: (success, success and within limits), with our FK."""
    q = np.asarray(q, dtype=np.float64)
    solved = np.all(np.isfinite(q), axis=-1)
    q_safe = np.where(solved[:, None], q, 0.0)
    T = robot.fk(q_safe)
    position_error = np.linalg.norm(T[:, :3, 3] - T_target[:, :3, 3], axis=-1)
    orientation_error = np.degrees(rotation_angle_between(T[:, :3, :3], T_target[:, :3, :3]))
    ok = solved & (position_error < POSITION_TOLERANCE_MM) & (orientation_error < ORIENTATION_TOLERANCE_DEG)
    within = np.all(robot.limit_excess(q_safe) == 0.0, axis=-1)
    return ok, ok & within


def row(name: str, robot: Robot, T: np.ndarray, q: np.ndarray, seconds: np.ndarray) -> Row:
    ok, in_limits = judge(robot, T, q)
    us = np.asarray(seconds) * 1e6
    return Row(name, len(T), ok.mean(), in_limits.mean(), float(np.median(us)), float(np.percentile(us, 99)))


def seed_rad(robot: Robot) -> np.ndarray:
    return robot.limits_rad.mean(axis=1)


# --------------------------------------------------------------------- solvers
def hydm_single(robot: Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.full((len(T), 6), np.nan)
    seconds = np.empty(len(T))
    for i in range(len(T)):
        started = time.perf_counter()
        result = robot.ik(T[i])
        seconds[i] = time.perf_counter() - started
        if bool(result.reachable):
            q[i] = result.joints
    return q, seconds


def hydm_batch(robot: Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    robot.ik(T[:10])  # warm-up, as the single-pose loop's first calls are
    started = time.perf_counter()
    result = robot.ik(T)
    elapsed = time.perf_counter() - started
    q = np.where(np.asarray(result.reachable)[:, None], result.joints, np.nan)
    return q, np.full(len(T), elapsed / len(T))


def rtb_robot(robot: Robot):
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for i, (a_mm, alpha, d_mm, offset) in enumerate(robot.dh_table):
        links.append(
            rtb.RevoluteMDH(a=a_mm / MM_PER_M, alpha=alpha, d=d_mm / MM_PER_M, offset=offset, qlim=robot.limits_rad[i])
        )

    def se3(T_mm: np.ndarray) -> SE3:
        T_m = T_mm.copy()
        T_m[:3, 3] /= MM_PER_M
        return SE3(T_m, check=False)

    return rtb.DHRobot(links, name="HydM", base=se3(robot.T_world_base), tool=se3(robot.T_flange_tool)), se3


def rtb_lm(robot: Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    arm, se3 = rtb_robot(robot)
    q0 = seed_rad(robot)
    q = np.full((len(T), 6), np.nan)
    seconds = np.empty(len(T))
    for i in range(len(T)):
        target = se3(T[i])
        started = time.perf_counter()
        solution = arm.ik_LM(target, q0=q0, ilimit=50, slimit=100, tol=1e-12, joint_limits=True)
        seconds[i] = time.perf_counter() - started
        q_i, success = (solution.q, solution.success) if hasattr(solution, "success") else solution[:2]
        if success:
            q[i] = q_i
    return q, seconds


def ikpy_chain(robot: Robot):
    from ikpy.chain import Chain

    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as handle:
        handle.write(robot_to_urdf(robot))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        probe = Chain.from_urdf_file(handle.name, base_elements=["world"])
        mask = [link.joint_type in ("revolute", "continuous") for link in probe.links]
        chain = Chain.from_urdf_file(handle.name, base_elements=["world"], active_links_mask=mask)
    Path(handle.name).unlink()
    return chain, np.array(mask)


def ikpy_solve(robot: Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    chain, mask = ikpy_chain(robot)
    initial = np.zeros(len(chain.links))
    initial[mask] = seed_rad(robot)
    q = np.full((len(T), 6), np.nan)
    seconds = np.empty(len(T))
    for i in range(len(T)):
        target = T[i].copy()
        target[:3, 3] /= MM_PER_M
        started = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = chain.inverse_kinematics_frame(target, initial_position=initial, orientation_mode="all")
        seconds[i] = time.perf_counter() - started
        q[i] = np.asarray(full)[mask]
    return q, seconds


# --------------------------------------------------------------------- report
def table(rows: list[Row]) -> str:
    reference = rows[0].median_us
    lines = [
        "| solver | targets | success | success in limits | median per solve | p99 per solve | median vs HydM single |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r.solver} | {r.targets} | {100 * r.success:.1f} % | {100 * r.in_limits:.1f} % | "
            f"{_time(r.median_us)} | {_time(r.p99_us)} | {r.median_us / reference:.2f}x |"
        )
    return "\n".join(lines)


def _time(us: float) -> str:
    return f"{us:.2f} µs" if us < 1000 else f"{us / 1000:.2f} ms"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="random in-limit targets (default 2000)")
    parser.add_argument("--ikpy-n", type=int, default=None, help="how many of them ikpy solves (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    robot = Robot.default()
    _, T = targets(robot, args.n, args.seed)
    rows = [
        row("HydM closed form, one pose per call", robot, T, *hydm_single(robot, T)),
        row(f"HydM closed form, one batch call of {args.n}", robot, T, *hydm_batch(robot, T)),
    ]
    missing = []
    try:
        import roboticstoolbox

        name = f"Robotics Toolbox {roboticstoolbox.__version__} ik_LM (C++ LM, joint limits)"
        rows.append(row(name, robot, T, *rtb_lm(robot, T)))
    except ImportError as exc:
        missing.append(f"roboticstoolbox-python ({exc})")
    try:
        import ikpy

        n = args.n if args.ikpy_n is None else min(args.ikpy_n, args.n)
        version = getattr(ikpy, "__version__", "")
        rows.append(row(f"ikpy {version} inverse_kinematics_frame", robot, T[:n], *ikpy_solve(robot, T[:n])))
    except ImportError as exc:
        missing.append(f"ikpy ({exc})")
    print(f"{args.n} random in-limit targets (seed {args.seed}); success: our FK within ")
    print(f"{POSITION_TOLERANCE_MM} mm and {ORIENTATION_TOLERANCE_DEG} deg of the target.\n")
    print(table(rows))
    for name in missing:
        print(f"\nnot installed: {name}; pip install -e '.[peers]'")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
