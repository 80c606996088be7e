"""Saved poses: ``/v1/poses`` create, list, get, replace, delete.

A pose is saved only when reachable: the route solves IK (seeded with
``seed_deg``) and stores the chosen joints with the pose. Store errors become
problem details here: 404 unknown id, 409 duplicate name or pose in use by a
plan, 422 bad field or unreachable pose. Semantics: ``docs/plans.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter, Response

from app.api.convert import pose_matrix
from app.api.deps import JSON_BODY, Limit, Offset, RobotDep, StoreDep, StoreId
from app.core.errors import PROBLEM_TYPE_PREFIX, ProblemError, problem_responses, store_errors
from app.plans_service import UnreachablePoseError, solve_pose
from app.schemas_plans import PoseCreate, PoseOut, PosePage
from app.store import (
    PoseRecord,
)

router = APIRouter(prefix="/v1/poses", tags=["poses"], responses=problem_responses(400, 422))


def pose_out(record: PoseRecord) -> dict[str, Any]:
    """A store record as the API's :class:`PoseOut` body."""
    return {
        "id": record.id,
        "name": record.name,
        "pose": {"position_mm": list(record.position_mm), "euler_zyz_deg": list(record.euler_zyz_deg)},
        "joints_deg": list(record.joints_deg),
        "note": record.note,
        "created_at": record.created_at,
        "updated_at": record.updated_at,
    }


def _solve(robot: RobotDep, body: PoseCreate) -> dict[str, Any]:
    """The stored fields of a request: position, z-y-z Euler angles [deg] and the IK joints [deg].

    The rule (reachable only; Euler angles as given stored verbatim) is :func:`app.plans_service.solve_pose`,
    shared with the viewer.
    """
    T = pose_matrix(body.pose, ("body", "pose"))
    seed = None if body.seed_deg is None else np.radians(body.seed_deg)
    try:
        return solve_pose(robot, T, seed, body.pose.euler_zyz_deg).fields()
    except UnreachablePoseError as exc:
        raise ProblemError(
            422,
            f"pose: {exc}",
            type_=PROBLEM_TYPE_PREFIX + "unreachable",
            errors=[{"loc": ["body", "pose"], "msg": exc.reason, "type": exc.code}],
        ) from None


@router.post(
    "",
    status_code=201,
    summary="Save a named pose",
    dependencies=JSON_BODY,
    responses=problem_responses(409, 415, 422),
)
def create_pose(body: PoseCreate, robot: RobotDep, store: StoreDep, response: Response) -> PoseOut:
    """Solve IK for the pose (nearest ``seed_deg``) and save it with the chosen joints.

    409 if the name is taken; 422 if the pose is invalid or unreachable (``errors[0].type`` is
    the IK's reason code).
    """
    fields = _solve(robot, body)
    with store_errors():
        record = store.create_pose(body.name, note=body.note, **fields)
    response.headers["Location"] = f"/v1/poses/{record.id}"
    return PoseOut.model_validate(pose_out(record))


@router.get("", summary="List saved poses")
def list_poses(store: StoreDep, limit: Limit = 100, offset: Offset = 0) -> PosePage:
    """Poses in id order: ``{"items": [...], "total": n}``."""
    with store_errors():
        page = store.list_poses(limit=limit, offset=offset)
    return PosePage.model_validate({"items": [pose_out(p) for p in page.items], "total": page.total})


@router.get("/{pose_id}", summary="One saved pose", responses=problem_responses(404))
def get_pose(pose_id: StoreId, store: StoreDep) -> PoseOut:
    """The pose with this id; 404 if there is none."""
    with store_errors():
        return PoseOut.model_validate(pose_out(store.get_pose(pose_id)))


@router.put(
    "/{pose_id}",
    summary="Replace a saved pose",
    dependencies=JSON_BODY,
    responses=problem_responses(404, 409, 415, 422),
)
def replace_pose(pose_id: StoreId, body: PoseCreate, robot: RobotDep, store: StoreDep) -> PoseOut:
    """Replace name, pose (joints solved again) and note. Plans using the pose follow it."""
    with store_errors():
        store.get_pose(pose_id)  # 404 before a possible 422 for the pose
    fields = _solve(robot, body)
    with store_errors():
        return PoseOut.model_validate(pose_out(store.update_pose(pose_id, name=body.name, note=body.note, **fields)))


@router.delete("/{pose_id}", status_code=204, summary="Delete a saved pose", responses=problem_responses(404, 409))
def delete_pose(pose_id: StoreId, store: StoreDep) -> Response:
    """Delete the pose; 409 (naming the plans) while a plan uses it."""
    with store_errors():
        store.delete_pose(pose_id)
    return Response(status_code=204)
