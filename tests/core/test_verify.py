"""The paper's §3.5 verification (``hydm_core._verify``) and the ``hydm verify`` command."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from hydm_core import InvalidInputError, Robot, verify

REPO = Path(__file__).resolve().parents[2]


def test_verify_on_thousands_of_samples_has_no_failures():
    report = verify(Robot.default(), samples=5000, seed=3)
    assert report.samples == 5000
    assert report.failures == 0 and report.unreachable == 0
    assert report.max_joint_error_rad < 1e-9
    assert 0.0 <= report.mean_joint_error_rad <= report.max_joint_error_rad
    assert report.max_position_residual_mm < 1e-6
    assert report.max_orientation_residual_deg < 1e-6
    assert report.paper_solver_failures == 0
    assert report.paper_solver_max_joint_error_rad < 1e-7


def test_verify_in_small_chunks_gives_the_same_figures():
    a = verify(Robot.default(), samples=1000, seed=9)
    b = verify(Robot.default(), samples=1000, seed=9, chunk=7)
    assert (a.failures, a.max_joint_error_rad) == (b.failures, b.max_joint_error_rad)


def test_verify_is_reproducible_for_a_seed():
    a = verify(Robot.default(), samples=500, seed=4)
    b = verify(Robot.default(), samples=500, seed=4)
    assert a.max_joint_error_rad == b.max_joint_error_rad


@pytest.mark.parametrize("samples", [0, -1, 2.5, "10", True])
def test_verify_refuses_a_bad_sample_count(samples):
    with pytest.raises(InvalidInputError):
        verify(Robot.default(), samples=samples)


FIGURES = [
    "samples", "failures", "max joint error", "mean joint error", "max position residual",
    "max orientation residual", "elapsed", "poses/s",
]  # fmt: skip


def check_output(text: str) -> None:
    for label in FIGURES:
        assert label in text, label
    assert re.search(r"^samples\s+2000$", text, re.M)
    assert re.search(r"^failures\s+0$", text, re.M)
    error = float(re.search(r"^max joint error\s+(\S+) rad$", text, re.M).group(1))
    assert error < 1e-9


def test_cli_verify_prints_the_figures_and_exits_0(capsys):
    code = main(["verify", "--samples", "2000", "--seed", "1"])
    out = capsys.readouterr().out
    assert code == 0
    check_output(out)


def test_cli_verify_runs_as_a_module():
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "verify", "--samples", "2000", "--seed", "1"],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    check_output(done.stdout)


@pytest.mark.parametrize("value", ["0", "-5", "abc", "1e3"])
def test_cli_verify_refuses_a_bad_sample_count_without_a_traceback(value):
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "verify", "--samples", value],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "samples" in done.stderr


def test_cli_verify_refuses_a_bad_robot_file_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("a2_mm = -1\n", encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "verify", "--samples", "10", "--robot", str(bad)],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "hydm verify:" in done.stderr
