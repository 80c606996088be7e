"""Load smoke test: 3 s of mixed FK / IK / batch traffic from 8 clients against a real server, zero errors.

The full benchmark is ``python bench/load_test.py`` (30 s, 32 clients; figures in docs/deploy.md).
"""

from __future__ import annotations

import asyncio
import importlib.util
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_bench():
    spec = importlib.util.spec_from_file_location("load_test", ROOT / "bench" / "load_test.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_a_short_mixed_load_on_loopback_has_zero_errors(tmp_path):
    bench = load_bench()
    # The load runs in a thread of its own: a session-wide Playwright (sync API) may hold this thread's loop.
    with bench.ApiServer(tmp_path / "data") as server, ThreadPoolExecutor(max_workers=1) as pool:
        report = pool.submit(asyncio.run, bench.run_load(server.url, duration_s=3.0, clients=8)).result()
    print("\n" + report.table())
    assert report.errors == []
    assert all(len(latencies) > 0 for latencies in report.latencies_s.values()), report.table()
    assert report.requests / report.wall_s > 20, report.table()  # far below what it does; catches a stall
