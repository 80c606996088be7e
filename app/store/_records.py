"""Immutable values read from and written to the store. Units in every field name."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")

MOTIONS = ("joint", "linear")


@dataclass(frozen=True)
class PoseRecord:
    """A saved pose.

    Attributes:
        id: store id.
        name: unique name (1-200 characters, surrounding whitespace removed).
        position_mm: TCP position in the world frame ``(x, y, z)`` [mm].
        euler_zyz_deg: TCP orientation, intrinsic z-y-z ``(alpha, beta, gamma)`` [deg].
        joints_deg: the joints chosen when saved (IK with the caller's seed) [deg].
        note: free text.
        created_at, updated_at: ISO 8601 UTC timestamps.
    """

    id: int
    name: str
    position_mm: tuple[float, float, float]
    euler_zyz_deg: tuple[float, float, float]
    joints_deg: tuple[float, float, float, float, float, float]
    note: str
    created_at: str
    updated_at: str


@dataclass(frozen=True)
class PlanStepInput:
    """One step of a plan as written: move to pose ``pose_id`` by ``motion``.

    Attributes:
        pose_id: a saved pose.
        motion: ``"joint"`` or ``"linear"``.
        speed: fraction of the joint speed limits in (0, 1], or ``None`` (full speed).
        tcp_speed_mm_s: TCP speed cap for linear moves [mm/s], or ``None``.
    """

    pose_id: int
    motion: str = "joint"
    speed: float | None = None
    tcp_speed_mm_s: float | None = None


@dataclass(frozen=True)
class PlanStepRecord:
    """One step of a stored plan (``position`` counts from 0); ``pose_name`` for display."""

    position: int
    pose_id: int
    pose_name: str
    motion: str
    speed: float | None
    tcp_speed_mm_s: float | None


@dataclass(frozen=True)
class PlanRecord:
    """A stored plan: a name, a note and its ordered steps."""

    id: int
    name: str
    note: str
    steps: tuple[PlanStepRecord, ...]
    created_at: str
    updated_at: str


@dataclass(frozen=True)
class Page(Generic[T]):
    """One page of a listing: ``items`` in id order and the ``total`` count of all rows."""

    items: tuple[T, ...]
    total: int
