"""Bounded load test of the REST API on 127.0.0.1: mixed FK / IK / small batches, concurrent clients.

Starts ``hydm api`` as a subprocess on a free loopback port (or uses ``--url`` of a
server you started, which must be on this machine), runs ``--clients`` concurrent
httpx.AsyncClient loops for ``--duration`` seconds, then prints throughput,
p50/p99 latency per request type and the error count. Exit status 1 on any error
(a non-2xx answer or a transport error), 0 otherwise.

    python bench/load_test.py                      # 30 s, 32 clients
    python bench/load_test.py --duration 5 --clients 8

Mix per request: 45 % POST /v1/fk, 40 % POST /v1/ik, 15 % a batch of 10
(FK or IK alternately). IK targets come from FK of random in-limit joints, so
most are reachable; a few are out of reach on purpose (still a 200).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlparse

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydm_core import Robot, matrix_to_quaternion_wxyz  # noqa: E402

BATCH_SIZE = 10
LOOPBACK = ("127.0.0.1", "localhost", "::1")


@dataclass
class Report:
    """What a run measured: latencies [s] per request type, errors, wall time [s]."""

    latencies_s: dict[str, list[float]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    clients: int = 0

    @property
    def requests(self) -> int:
        return sum(len(v) for v in self.latencies_s.values())

    def table(self) -> str:
        lines = [
            f"{self.requests} requests from {self.clients} clients in {self.wall_s:.1f} s: "
            f"{self.requests / self.wall_s:.0f} requests/s, {len(self.errors)} errors",
            f"{'type':<10} {'count':>7} {'req/s':>7} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}",
        ]
        for kind, values in sorted(self.latencies_s.items()):
            ms = np.array(values) * 1e3
            lines.append(
                f"{kind:<10} {len(ms):>7} {len(ms) / self.wall_s:>7.0f} {np.percentile(ms, 50):>8.2f} "
                f"{np.percentile(ms, 99):>8.2f} {ms.max():>8.2f}"
            )
        for error in self.errors[:10]:
            lines.append(f"error: {error}")
        return "\n".join(lines)


def make_requests(count: int, seed: int) -> dict[str, list[dict]]:
    """Request bodies of each type, from random in-limit joints."""
    robot = Robot.default()
    rng = np.random.default_rng(seed)
    lower, upper = robot.limits_rad.T
    q = rng.uniform(lower, upper, size=(count, 6))
    T = robot.fk(q)
    T[::20, :3, 3] *= 5.0  # every 20th target out of reach: still a 200, through the other code path
    quaternions = matrix_to_quaternion_wxyz(T[:, :3, :3])
    poses = [{"position_mm": T[i, :3, 3].tolist(), "quaternion_wxyz": quaternions[i].tolist()} for i in range(count)]
    joints = np.degrees(q).tolist()
    return {
        "fk": [{"joints_deg": j, "include_frames": False} for j in joints],
        "ik": [{"pose": p} for p in poses],
        "fk_batch": [{"joints_deg": joints[i : i + BATCH_SIZE]} for i in range(0, count - BATCH_SIZE, BATCH_SIZE)],
        "ik_batch": [{"poses": poses[i : i + BATCH_SIZE]} for i in range(0, count - BATCH_SIZE, BATCH_SIZE)],
    }


PATHS = {"fk": "/v1/fk", "ik": "/v1/ik", "fk_batch": "/v1/fk/batch", "ik_batch": "/v1/ik/batch"}


async def run_load(url: str, duration_s: float, clients: int, seed: int = 0) -> Report:
    """``clients`` concurrent request loops against ``url`` for ``duration_s`` seconds."""
    host = urlparse(url).hostname
    if host not in LOOPBACK:
        raise SystemExit(f"load_test: refusing a non-loopback target {host!r}")
    bodies = make_requests(2000, seed)
    report = Report(latencies_s={kind: [] for kind in PATHS}, clients=clients)
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    deadline = time.monotonic() + duration_s

    async def client_loop(k: int, http: httpx.AsyncClient) -> None:
        rng = np.random.default_rng(seed * 1000 + k)
        n = 0
        while time.monotonic() < deadline:
            u = rng.random()
            kind = "fk" if u < 0.45 else "ik" if u < 0.85 else ("fk_batch" if n % 2 else "ik_batch")
            body = bodies[kind][int(rng.integers(len(bodies[kind])))]
            started = time.perf_counter()
            try:
                response = await http.post(PATHS[kind], json=body)
                elapsed = time.perf_counter() - started
                if response.status_code != 200:
                    report.errors.append(f"{kind}: {response.status_code} {response.text[:200]}")
                else:
                    report.latencies_s[kind].append(elapsed)
            except httpx.HTTPError as exc:
                report.errors.append(f"{kind}: {type(exc).__name__}: {exc}")
            n += 1

    started = time.monotonic()
    async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as http:
        await asyncio.gather(*(client_loop(k, http) for k in range(clients)))
    report.wall_s = time.monotonic() - started
    return report


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class ApiServer:
    """``hydm api`` as a subprocess on a free loopback port, for the duration of a ``with`` block."""

    def __init__(self, data_dir: str | Path, start_timeout_s: float = 30.0) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data_dir = Path(data_dir)
        self.start_timeout_s = start_timeout_s
        self.process: subprocess.Popen | None = None

    def __enter__(self) -> ApiServer:
        env = {k: v for k, v in os.environ.items() if not k.startswith("HYDM_")}
        env |= {
            "HYDM_HOST": "127.0.0.1",
            "HYDM_PORT": str(self.port),
            "HYDM_DATA_DIR": str(self.data_dir),
            "HYDM_LOG_LEVEL": "warning",
        }
        self.process = subprocess.Popen([sys.executable, "-m", "app.cli", "api"], cwd=ROOT, env=env)
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline and self.process.poll() is None:
            try:
                if httpx.get(self.url + "/readyz", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.__exit__()
        raise RuntimeError("hydm api did not become ready")

    def __exit__(self, *exc: object) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of load (default 30, at most 300)")
    parser.add_argument("--clients", type=int, default=32, help="concurrent clients (default 32, at most 256)")
    parser.add_argument("--url", help="a running server on this machine (default: start hydm api)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    duration = min(max(args.duration, 0.5), 300.0)
    clients = min(max(args.clients, 1), 256)
    if args.url:
        report = asyncio.run(run_load(args.url, duration, clients, args.seed))
    else:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="hydm-load-") as data_dir, ApiServer(data_dir) as server:
            report = asyncio.run(run_load(server.url, duration, clients, args.seed))
    print(report.table())
    return 1 if report.errors or report.requests == 0 else 0


if __name__ == "__main__":
    raise SystemExit(main())
