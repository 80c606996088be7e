"""The ASGI app: ``create_app()`` builds it, ``app`` is the default one (``uvicorn app.main:app``).

Everything the app needs is made in :func:`create_app` and kept on ``app.state``
(settings, robot): there is nothing global and mutable. Routers and middleware are
listed in :data:`ROUTERS` and :func:`middleware_stack`, so later features (poses
and plans routers, API-key auth, metrics, JSON logs) are one line each.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.utils import get_openapi
from fastapi.staticfiles import StaticFiles
from starlette.middleware import Middleware

import hydm_core
from app.api.middleware import BodyCapMiddleware, CatchAllMiddleware
from app.api.routes import health, kinematics, pages, plans, poses, robot, verify
from app.api.routes.pages import DOCS_ASSETS_DIR, STATIC_DIR
from app.core.config import Settings
from app.core.errors import Problem, install_problem_handlers, problem_responses
from app.store import Store
from hydm_core import HydmError, Robot

log = logging.getLogger("hydm.api")

ROUTERS: list[APIRouter] = [
    pages.router,
    health.router,
    robot.router,
    kinematics.router,
    verify.router,
    poses.router,
    plans.router,
]
"""Every router, in registration order."""

DESCRIPTION = """\
Closed-form kinematics of the HydM six-joint hydraulic manipulator (modified DH,
paper Table 1). Lengths in millimetres, angles in degrees, named in every field.
Errors are RFC 9457 problem details (`application/problem+json`).
"""


def middleware_stack(settings: Settings) -> list[Middleware]:
    """The middleware, outermost first."""
    stack = [Middleware(CatchAllMiddleware), Middleware(BodyCapMiddleware, max_bytes=settings.max_body_bytes)]
    if settings.cors_origins:
        stack.append(
            Middleware(
                CORSMiddleware,
                allow_origins=settings.cors_origins,
                allow_methods=["GET", "POST"],
                allow_headers=["Content-Type"],
            )
        )
    return stack


def _openapi(app: FastAPI, settings: Settings) -> Callable[[], dict[str, Any]]:
    """OpenAPI with the hand-read batch bodies in the components and the runtime batch cap as maxItems."""

    def build() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            components.setdefault("Problem", Problem.model_json_schema(ref_template="#/components/schemas/{model}"))
            for model in kinematics.BATCH_MODELS:
                model_schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
                for name, definition in model_schema.pop("$defs", {}).items():
                    components.setdefault(name, definition)
                components.setdefault(model.__name__, model_schema)
            components["FKBatchRequest"]["properties"]["joints_deg"]["maxItems"] = settings.max_batch
            components["IKBatchRequest"]["properties"]["poses"]["maxItems"] = settings.max_batch
            components["VerifyRequest"]["properties"]["samples"]["maximum"] = settings.max_verify_samples
            _integer_bounds(schema)
            app.openapi_schema = schema
        return app.openapi_schema

    return build


def _integer_bounds(node: Any) -> None:
    """Integral bounds of ``integer`` schemas back to ints, in place.

    FastAPI's OpenAPI model stores ``minimum``/``maximum`` as floats, so ``ge=1`` on an
    int became ``minimum: 1.0`` and generators (schemathesis) then send ``8198.0``,
    which the strict integer fields rightly refuse.
    """
    if isinstance(node, dict):
        if node.get("type") == "integer":
            for key in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
                value = node.get(key)
                if isinstance(value, float) and value.is_integer():
                    node[key] = int(value)
        for child in node.values():
            _integer_bounds(child)
    elif isinstance(node, list):
        for child in node:
            _integer_bounds(child)


def create_app(settings: Settings | None = None, robot: Robot | None = None) -> FastAPI:
    """Build the API.

    Args:
        settings: default ``Settings()`` (``HYDM_*`` environment variables).
        robot: the model to serve; default: loaded from ``settings`` at start-up.
    """
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if app.state.robot is None:
            app.state.robot = settings.load_robot()
        opened_store = getattr(app.state, "store", None) is None
        if opened_store:  # the poses and plans store, in settings.data_dir
            app.state.store = Store(settings.data_dir)
        yield
        if opened_store:
            app.state.store.close()
            app.state.store = None

    app = FastAPI(
        title="HydM kinematics API",
        version=hydm_core.__version__,
        description=DESCRIPTION,
        docs_url=None,  # offline versions in pages.router
        redoc_url=None,
        lifespan=lifespan,
        middleware=middleware_stack(settings),
        responses=problem_responses(500),
    )
    app.state.settings = settings
    app.state.robot = robot
    install_problem_handlers(app)
    app.mount("/docs-assets", StaticFiles(directory=DOCS_ASSETS_DIR), name="docs-assets")
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    for router in ROUTERS:
        app.include_router(router)
    app.openapi = _openapi(app, settings)  # type: ignore[method-assign]
    return app


def run_api(host: str | None = None, port: int | None = None) -> int:
    """Serve the API with uvicorn until interrupted; ``None`` means "from the settings". Returns an exit code."""
    import uvicorn

    settings = Settings()
    try:
        robot_model = settings.load_robot()
    except HydmError as exc:
        print(f"hydm api: {exc}", file=sys.stderr)
        return 2
    try:
        uvicorn.run(
            create_app(settings, robot_model),
            host=settings.host if host is None else host,
            port=settings.port if port is None else port,
            log_level=settings.log_level,
        )
    except SystemExit as exc:  # uvicorn exits this way when it cannot bind
        return exc.code if isinstance(exc.code, int) else 1
    except KeyboardInterrupt:
        return 0
    return 0


app = create_app()
