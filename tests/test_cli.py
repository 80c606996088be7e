"""The ``hydm`` command refuses bad settings with a clear message, not a traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize(
    ("command", "variable", "value"),
    [("api", "HYDM_PORT", "abc"), ("serve", "HYDM_LOG_LEVEL", "loud"), ("viewer", "HYDM_MAX_BATCH", "0")],
)
def test_a_bad_setting_is_named_and_exits_2_without_a_traceback(command, variable, value, tmp_path):
    env = dict(os.environ, **{variable: value}, HYDM_DATA_DIR=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", command], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2, done.stderr
    assert f"invalid setting {variable}" in done.stderr
    assert "Traceback" not in done.stderr
