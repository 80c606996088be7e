"""``GET /metrics``: this app's counters and histograms in the Prometheus text format (app/core/metrics.py)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from app.core.metrics import CONTENT_TYPE

router = APIRouter(tags=["metrics"])


@router.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    responses={200: {"description": "Prometheus text format 0.0.4", "content": {"text/plain": {}}}},
)
async def get_metrics(request: Request) -> Response:
    """Request counts and latencies by method, route template and status; IK outcomes by reason code.

    Needs the API key only with HYDM_API_KEY_REQUIRED_FOR_ALL (a Prometheus scrape job sends it
    with ``authorization: {credentials: ...}``).
    """
    return Response(request.app.state.metrics.exposition(), media_type=CONTENT_TYPE)
