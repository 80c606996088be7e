"""Forward and inverse kinematics, single and batch, and the Jacobian.

Batches are answered by ONE vectorised core call (``robot.fk(q)``,
``robot.ik(T, seed)``). Their bodies are parsed and validated by pydantic's Rust
JSON path (``TypeAdapter.validate_json``) and their answers serialised with
``pydantic_core.to_json`` into a ready ``Response``: the schemas are the same as
everywhere (and declared in OpenAPI), only the per-item Python work is skipped.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pydantic_core
from fastapi import APIRouter, Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import TypeAdapter, ValidationError
from starlette.concurrency import run_in_threadpool

from app.api.convert import fk_results, ik_results, pose_matrices, pose_matrix
from app.api.deps import JSON_BODY, RobotDep, SettingsDep
from app.core.errors import ProblemError, core_errors, problem_responses
from app.core.metrics import Metrics
from app.core.security import READ_ONLY
from app.schemas import (
    FKBatchRequest,
    FKBatchResponse,
    FKRequest,
    FKResponse,
    IKBatchRequest,
    IKBatchResponse,
    IKRequest,
    IKResponse,
    JacobianRequest,
    JacobianResponse,
    LeanFKBatchRequest,
    LeanIKBatchRequest,
)
from hydm_core import NEAR_SINGULAR_SIGMA, Robot

router = APIRouter(
    prefix="/v1", tags=["kinematics"], responses=problem_responses(400, 413, 415, 422), dependencies=[READ_ONLY]
)

BATCH_MODELS = (FKBatchRequest, IKBatchRequest)
"""Request bodies read by hand (fast path); ``app.main`` adds them to the OpenAPI components."""

_FK_BATCH = TypeAdapter(LeanFKBatchRequest)
_IK_BATCH = TypeAdapter(LeanIKBatchRequest)


def _solve(robot: Robot, T: np.ndarray, seed: np.ndarray | None, all_solutions: bool):
    # The core skips branches the limits exclude unless every branch is asked for.
    return robot.ik(T, seed, branches="all" if all_solutions else "feasible")


def _body_schema(model: type) -> dict[str, Any]:
    ref = {"$ref": f"#/components/schemas/{model.__name__}"}
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": ref}}}}


def _parse(body: bytes, adapter: TypeAdapter) -> Any:
    try:
        return adapter.validate_json(body)
    except ValidationError as exc:
        errors = [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_input=False, include_context=False)]
        raise RequestValidationError(errors) from None


def _radians_or_none(values_deg: Any) -> np.ndarray | None:
    """An optional joint vector [deg] -> [rad] (``None`` stays ``None``)."""
    return None if values_deg is None else np.radians(np.asarray(values_deg, dtype=np.float64))


def _check_batch(count: int, max_batch: int) -> None:
    if count > max_batch:
        raise ProblemError(
            413,
            f"batch of {count} items exceeds the limit of {max_batch} (HYDM_MAX_BATCH)",
            title="Batch Too Large",
            type_="urn:hydm:problem:batch-too-large",
        )


def _json(payload: dict[str, Any]) -> Response:
    # Nullable fields are already None (convert.nullable) and the numbers that must be there are checked
    # (convert.require_finite); "null" only keeps a stray NaN from making the body invalid JSON.
    return Response(pydantic_core.to_json(payload, inf_nan_mode="null"), media_type="application/json")


@router.post("/fk", summary="Forward kinematics", dependencies=JSON_BODY, response_model=FKResponse)
async def fk(request: FKRequest, robot: RobotDep) -> dict[str, Any]:
    """Joints [deg] -> the tool pose in every representation, the joint frames, and limit violations."""
    q = np.radians(np.asarray(request.joints_deg, dtype=np.float64))[None]
    return fk_results(robot, q, request.include_frames)[0]


@router.post("/ik", summary="Inverse kinematics", dependencies=JSON_BODY, response_model=IKResponse)
async def ik(request: IKRequest, robot: RobotDep, http: Request) -> dict[str, Any]:
    """A pose -> the within-limits solution nearest the seed, or why there is none (still a 200).

    With ``all_solutions`` every one of the 8 branches is returned, solved or not.
    """
    T = pose_matrix(request.pose, ("body", "pose"))
    seed = _radians_or_none(request.seed_deg)
    with core_errors(("body", "pose")):
        result = _solve(robot, T, seed, request.all_solutions)
    http.app.state.metrics.observe_ik(result.status)
    return ik_results(result, request.all_solutions)[0]


@router.post(
    "/fk/batch",
    summary="Forward kinematics of many joint vectors",
    dependencies=JSON_BODY,
    response_model=FKBatchResponse,
    openapi_extra=_body_schema(FKBatchRequest),
)
async def fk_batch(request: Request, robot: RobotDep, settings: SettingsDep) -> Response:
    """Up to HYDM_MAX_BATCH joint vectors in one vectorised call; results in input order."""
    return await run_in_threadpool(_fk_batch, await request.body(), robot, settings.max_batch)


def _fk_batch(raw: bytes, robot: Robot, max_batch: int) -> Response:
    # In the thread pool: parsing and solving a large batch must not stall the event loop.
    body: LeanFKBatchRequest = _parse(raw, _FK_BATCH)
    _check_batch(len(body["joints_deg"]), max_batch)
    q = np.radians(np.asarray(body["joints_deg"], dtype=np.float64))
    return _json({"results": fk_results(robot, q, body.get("include_frames", False))})


@router.post(
    "/ik/batch",
    summary="Inverse kinematics of many poses",
    dependencies=JSON_BODY,
    response_model=IKBatchResponse,
    openapi_extra=_body_schema(IKBatchRequest),
)
async def ik_batch(request: Request, robot: RobotDep, settings: SettingsDep) -> Response:
    """Up to HYDM_MAX_BATCH poses in one vectorised call; results in input order, each shaped like ``/v1/ik``'s."""
    metrics = request.app.state.metrics
    return await run_in_threadpool(_ik_batch, await request.body(), robot, settings.max_batch, metrics)


def _ik_batch(raw: bytes, robot: Robot, max_batch: int, metrics: Metrics) -> Response:
    body: LeanIKBatchRequest = _parse(raw, _IK_BATCH)
    _check_batch(len(body["poses"]), max_batch)
    T = pose_matrices(body["poses"], ("body", "poses"))
    seed = _radians_or_none(body.get("seed_deg"))
    all_solutions = body.get("all_solutions", False)
    with core_errors(("body", "poses")):
        result = _solve(robot, T, seed, all_solutions)
    metrics.observe_ik(result.status)  # one count per pose
    return _json({"results": ik_results(result, all_solutions)})


@router.post("/jacobian", summary="Jacobian and singularity measures", dependencies=JSON_BODY)
async def jacobian(request: JacobianRequest, robot: RobotDep) -> JacobianResponse:
    """The 6x6 geometric Jacobian at the TCP (world frame), manipulability and a near-singular flag."""
    q = np.radians(np.asarray(request.joints_deg, dtype=np.float64))
    J = robot.jacobian(q)
    J_per_deg = J * np.array([np.pi / 180.0] * 3 + [1.0] * 3)[:, None]  # linear rows [mm/rad] -> [mm/deg]
    m = robot.manipulability(q)
    condition = float(m.condition_number)
    return JacobianResponse.model_validate(
        {
            "jacobian": J_per_deg.tolist(),
            "manipulability": {
                "yoshikawa": float(m.yoshikawa),
                "min_singular_value": float(m.min_singular_value),
                "condition_number": condition if np.isfinite(condition) else None,
                "near_singular": bool(m.near_singular),
                "near_singular_threshold": NEAR_SINGULAR_SIGMA,
            },
        }
    )
