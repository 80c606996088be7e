"""Test-wide isolation: no HYDM_* setting leaks in from the machine, and no test writes ./data."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def isolated_settings(tmp_path_factory: pytest.TempPathFactory):
    """Clear ``HYDM_*`` variables and point the default data dir at a session temp dir."""
    saved = {key: value for key, value in os.environ.items() if key.startswith("HYDM_")}
    for key in saved:
        del os.environ[key]
    os.environ["HYDM_DATA_DIR"] = str(tmp_path_factory.mktemp("hydm-data"))
    yield
    os.environ.pop("HYDM_DATA_DIR", None)
    os.environ.update(saved)
