"""The README's curl block, run as printed against a live ``hydm api`` (only the port differs)."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = re.compile(r"#.*?\b([1-5]\d\d)\s*$")


def readme_curl_commands() -> list[tuple[str, int | None]]:
    """``(command, expected status or None for any 2xx)`` of the block under 'Every endpoint with curl'."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("### Every endpoint with curl", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, flags=re.S).group(1)
    commands = []
    for line in block.splitlines():
        if line.startswith("curl "):
            expected = EXPECTED.search(line)
            command = line.split("   #", 1)[0].strip()
            commands.append((command, int(expected.group(1)) if expected else None))
    return commands


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_every_readme_curl_example_works_as_printed(tmp_path):
    assert shutil.which("curl"), "curl is needed to run the README's examples"
    commands = readme_curl_commands()
    assert len(commands) >= 20
    port = free_port()
    env = dict(os.environ, HYDM_PORT=str(port), HYDM_DATA_DIR=str(tmp_path / "data"))
    server = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "api"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/readyz", timeout=1)
                break
            except OSError:
                assert time.monotonic() < deadline, "hydm api did not become ready"
                time.sleep(0.2)
        for command, expected in commands:
            runnable = command.replace("127.0.0.1:8000", f"127.0.0.1:{port}") + " -o /dev/null -w '%{http_code}'"
            done = subprocess.run(["bash", "-c", runnable], capture_output=True, text=True, timeout=30)
            assert done.returncode == 0, (command, done.stderr)
            status = int(done.stdout.strip())
            if expected is None:
                assert 200 <= status < 300, (command, status)
            else:
                assert status == expected, (command, status)
    finally:
        server.terminate()
        server.wait(timeout=15)
