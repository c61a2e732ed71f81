"""The OpenAPI document: FastAPI's, plus each rig's setup schema as a component, and every error status.

Every operation lists every status the error handlers can answer (derived from the error types in
app.errors, so a route added or changed elsewhere is documented without being touched here): a client,
and schemathesis' status-code check, may rely on the document naming each answer it can get.
"""

from __future__ import annotations

import copy
import json
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from sim.rigs import RIGS

from . import errors
from .live.setup_schema import setup_schema
from .schemas import SessionCreate, setup_component

_METHODS = ("get", "put", "post", "delete", "options", "head", "patch", "trace")


def _error_components(components: dict[str, Any]) -> str:
    """The envelope's JSON Schema among the components; its ``$ref``."""
    schema = errors.ErrorEnvelope.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, sub in schema.pop("$defs", {}).items():
        components.setdefault(name, sub)
    components.setdefault(errors.ErrorEnvelope.__name__, schema)
    return f"#/components/schemas/{errors.ErrorEnvelope.__name__}"


def _error_responses(ref: str) -> dict[str, dict[str, Any]]:
    out = {}
    for status, codes in errors.error_codes().items():
        text = errors.STATUS_TEXT.get(status, "Error")
        out[str(status)] = {"description": f"{text} (code: {', '.join(sorted(codes))})",
                            "content": {"application/json": {"schema": {"$ref": ref}}}}
    return out


def document_errors(schema: dict[str, Any]) -> None:
    """Add each error status an operation does not already describe (a route's own words stay)."""
    ref = _error_components(schema.setdefault("components", {}).setdefault("schemas", {}))
    responses = _error_responses(ref)
    for item in schema.get("paths", {}).values():
        for method in _METHODS:
            if method in item:
                documented = item[method].setdefault("responses", {})
                for status, response in responses.items():
                    if status not in documented or _is_fastapi_validation(documented[status]):
                        documented[status] = response
    # FastAPI's own 422 shape is never sent (app.errors answers with the envelope): drop it with its last use.
    text = json.dumps(schema["paths"])
    for name in ("HTTPValidationError", "ValidationError"):
        if f"/{name}\"" not in text:
            schema["components"]["schemas"].pop(name, None)


def _is_fastapi_validation(response: dict[str, Any]) -> bool:
    ref = response.get("content", {}).get("application/json", {}).get("schema", {}).get("$ref", "")
    return ref.endswith("/HTTPValidationError")


def one_rig_a_session(components: dict[str, Any]) -> None:
    """A new session's body as oneOf, one per rig: the setup it carries is the setup of the rig it names (the
    model alone admits any rig's setup beside any rig)."""
    base = components.get(SessionCreate.__name__)
    if base is None:
        return
    mapping = {}
    for kind in RIGS.values():
        name = f"{kind.name.capitalize()}{SessionCreate.__name__}"
        variant = copy.deepcopy(base)
        variant["title"] = name
        variant["properties"]["rig"] = {"type": "string", "const": kind.name, "title": "Rig"}
        variant["properties"]["setup"] = {**variant["properties"]["setup"],
                                          "anyOf": [{"$ref": _ref(setup_component(kind.name))}, {"type": "null"}]}
        components[name] = variant
        mapping[kind.name] = _ref(name)
    components[SessionCreate.__name__] = {"title": base.get("title", SessionCreate.__name__),
                                          "oneOf": [{"$ref": r} for r in mapping.values()],
                                          "discriminator": {"propertyName": "rig", "mapping": mapping}}


def _ref(name: str) -> str:
    return f"#/components/schemas/{name}"


def install(app: FastAPI) -> None:
    """``/openapi.json`` (and so ``/docs``) shows every setting with its range, unit and default."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(title=app.title, version=app.version, description=app.description,
                                 routes=app.routes)
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for kind in RIGS.values():
                name = setup_component(kind.name)
                components[name] = setup_schema(kind, name, app.state.settings.min_sample_period_s)
            one_rig_a_session(components)
            document_errors(schema)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
