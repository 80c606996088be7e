"""Benchmark of the kinematics core: batch IK/FK throughput, single-pose latency, peak memory.

Prints its figures; it asserts nothing (the machine is shared and noisy, so speed
is measured here, not in the tests). Run: ``python bench/bench_core.py``.

* batch IK / FK of 1,000,000 random in-limit poses, one core (numpy is not
  multi-threaded for these element-wise operations), best of ``--repeats`` runs
  after a warm-up run;
* single-pose IK / FK latency (the scalar path), median and p99 over many calls;
* peak resident memory of a fresh process that solves 1,000,000 poses.

Targets (issue 2): batch IK >= 2e6 poses/s, single IK <= 20 us, peak memory for
1e6 poses <= 1.5 GB.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time

import numpy as np

from hydm_core import Robot
from hydm_core._verify import sample_joints


def _best_of(fn, repeats: int) -> float:
    fn()  # warm-up: first touches of fresh memory are slow in this VM
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _latency_us(fn, args: list, rounds: int = 3) -> tuple[float, float]:
    samples = []
    for _ in range(rounds):
        for a in args:
            start = time.perf_counter_ns()
            fn(a)
            samples.append((time.perf_counter_ns() - start) / 1e3)
    return float(np.median(samples)), float(np.percentile(samples, 99))


def _vm_hwm_kib() -> int:
    """Peak resident set of this process [KiB] (VmHWM: per address space, unlike ru_maxrss,
    which Linux carries over from the parent across fork + exec)."""
    with open("/proc/self/status", encoding="ascii") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))


def _peak_memory_child(count: int, branches: str) -> None:
    robot = Robot.default()
    T = robot.fk(sample_joints(robot, count, np.random.default_rng(1)))
    result = robot.ik(T, branches=branches)
    assert bool(result.reachable.all())
    print(json.dumps({"maxrss_kib": _vm_hwm_kib()}))


def peak_memory_mib(count: int, branches: str) -> tuple[float, float]:
    """(peak RSS of a process that solves ``count`` poses, of one that only imports) [MiB]."""

    def run(code: str) -> float:
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
        return json.loads(out.strip().splitlines()[-1])["maxrss_kib"] / 1024

    here = sys.path[0]
    solve = (
        f"import sys; sys.path.insert(0, {here!r}); import bench_core; "
        f"bench_core._peak_memory_child({count}, {branches!r})"
    )
    idle = (
        f"import sys, json; sys.path.insert(0, {here!r}); import bench_core; "
        "print(json.dumps({'maxrss_kib': bench_core._vm_hwm_kib()}))"
    )
    return run(solve), run(idle)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--single", type=int, default=5_000, help="poses for the single-call latency")
    args = parser.parse_args()

    robot = Robot.default()
    rng = np.random.default_rng(0)
    q = sample_joints(robot, args.poses, rng)
    T = robot.fk(q)
    print(f"HydM core benchmark  {time.strftime('%Y-%m-%d %H:%M')}  {platform.machine()}  {platform.processor()}")
    print(f"python {platform.python_version()}  numpy {np.__version__}  poses {args.poses:,}")

    t_fk = _best_of(lambda: robot.fk(q), args.repeats)
    print(f"batch FK                      {args.poses / t_fk / 1e6:6.2f} M poses/s  ({t_fk * 1e3:.0f} ms)")
    for branches in ("feasible", "all"):
        t_ik = _best_of(lambda b=branches: robot.ik(T, branches=b), args.repeats)
        print(f"batch IK, branches={branches:<8}   {args.poses / t_ik / 1e6:6.2f} M poses/s  ({t_ik * 1e3:.0f} ms)")

    singles_q = list(q[: args.single])
    singles_T = list(T[: args.single])
    med, p99 = _latency_us(robot.fk, singles_q)
    print(f"single FK                     median {med:6.1f} us   p99 {p99:6.1f} us")
    for branches in ("feasible", "all"):
        med, p99 = _latency_us(lambda t, b=branches: robot.ik(t, branches=b), singles_T)
        print(f"single IK, branches={branches:<8}  median {med:6.1f} us   p99 {p99:6.1f} us")

    for branches in ("feasible", "all"):
        peak, idle = peak_memory_mib(args.poses, branches)
        print(
            f"peak RSS, {args.poses:,} poses IK ({branches})  {peak:7.0f} MiB "
            f"(interpreter + numpy alone: {idle:.0f} MiB)"
        )


if __name__ == "__main__":
    main()
