"""A session's controller: the student's own code, run in a sandbox, in place of the rig's built-in law."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import CurrentUser, Live, owned_session
from ..live.code import CodeBatch
from ..schemas import ControllerLoad, ControllerPublic

router = APIRouter(prefix="/sessions", tags=["sessions"])


def _public(batch: CodeBatch | None) -> ControllerPublic:
    if batch is None:
        return ControllerPublic(active=False)
    f = batch.fault
    fault = None if f is None else {"kind": f.kind, "message": f.message, "line": f.line, "traceback": f.traceback}
    return ControllerPublic(active=True, code=batch.code, output=batch.output, fault=fault)


@router.put("/{session_id}/controller", response_model=ControllerPublic,
            responses={503: {"description": "No sandbox on this server (sandbox_unavailable: student code is "
                                            "refused, never run unsandboxed), or none free now (sandbox_busy, "
                                            "with Retry-After)."}})
async def load_controller(session_id: str, body: ControllerLoad, user: CurrentUser, live: Live) -> ControllerPublic:
    """Drive the rig with your own code from rest (a syntax error or a failing reset is a 422 at its line)."""
    session = owned_session(live, session_id, user, write=True)
    return _public(await live.load_code(session, user, body.code, body.run))


@router.get("/{session_id}/controller", response_model=ControllerPublic)
async def read_controller(session_id: str, user: CurrentUser, live: Live) -> ControllerPublic:
    """Your code driving the rig, if any: what it printed, and why it stopped the rig if it did."""
    session = owned_session(live, session_id, user)
    return _public(live.runner.controllers.of(session))


@router.delete("/{session_id}/controller", status_code=204)
async def unload_controller(session_id: str, user: CurrentUser, live: Live) -> None:
    """Give the rig back its built-in controller (stopped, at rest)."""
    await live.unload_code(owned_session(live, session_id, user, write=True))
