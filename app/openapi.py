"""The OpenAPI document: FastAPI's, plus each rig's setup schema as a component."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from sim.rigs import RIGS

from .live.setup_schema import setup_schema
from .schemas import setup_component


def install(app: FastAPI) -> None:
    """``/openapi.json`` (and so ``/docs``) shows every setting with its range, unit and default."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(title=app.title, version=app.version, description=app.description,
                                 routes=app.routes)
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for kind in RIGS.values():
                name = setup_component(kind.name)
                components[name] = setup_schema(kind, name)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
