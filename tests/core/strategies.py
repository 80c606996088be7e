"""Hypothesis strategies and robot builders shared by the core tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from hydm_core import LinkLengths, Robot

DEFAULT_LIMITS_DEG = np.array([[-90, 90], [0, 120], [-125, -5], [-50, 70], [-150, -30], [-180, 180]], dtype=float)
"""Table 1 of the paper [deg], typed in independently of the robot file."""

WIDE_LIMITS_DEG = np.array([[-180, 180]] * 6, dtype=float)
"""Limits that admit (almost) every branch [deg]."""

angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
joints_any = st.lists(angle, min_size=6, max_size=6).map(np.array)
length = st.floats(10.0, 2000.0, allow_nan=False)
offset = st.floats(-500.0, 500.0, allow_nan=False)


@st.composite
def link_lengths(draw) -> LinkLengths:
    """Random but valid lengths [mm]: a2, a3 > 0, a4 >= 0, signed d1, d5, d6."""
    return LinkLengths(
        d1_mm=draw(offset),
        a2_mm=draw(length),
        a3_mm=draw(length),
        a4_mm=draw(st.floats(0.0, 500.0)),
        d5_mm=draw(offset),
        d6_mm=draw(offset),
    )


def unit(u: float) -> float:
    """Keep a hypothesis float in [0, 1] away from its ends (open limit intervals)."""
    return 1e-6 + (1 - 2e-6) * u


@st.composite
def joints_within(draw, limits_deg=DEFAULT_LIMITS_DEG) -> np.ndarray:
    """Joints [rad] strictly inside ``limits_deg``, uniform per joint."""
    lo, hi = np.radians(limits_deg[:, 0]), np.radians(limits_deg[:, 1])
    u = np.array([unit(draw(st.floats(0.0, 1.0))) for _ in range(6)])
    return lo + u * (hi - lo)


def make_robot(lengths: LinkLengths | None = None, limits_deg=DEFAULT_LIMITS_DEG, **kwargs) -> Robot:
    """A robot from explicit parameters (no file), default lengths unless given."""
    if lengths is None:
        lengths = LinkLengths(d1_mm=450.0, a2_mm=800.0, a3_mm=700.0, a4_mm=150.0, d5_mm=120.0, d6_mm=200.0)
    return Robot(lengths=lengths, limits_rad=np.radians(np.asarray(limits_deg, dtype=float)), **kwargs)


def sample_within(rng: np.random.Generator, count: int, limits_deg=DEFAULT_LIMITS_DEG) -> np.ndarray:
    """``count`` joint vectors [rad] uniform strictly inside ``limits_deg``, (count, 6)."""
    lo, hi = np.radians(limits_deg[:, 0]), np.radians(limits_deg[:, 1])
    return rng.uniform(lo, hi, size=(count, 6))
