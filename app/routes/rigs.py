"""The kinds of rig a session can run on, with their setup schemas and defaults."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import CurrentUser, Live
from ..live.engines import RIGS
from ..schemas import RigPublic, RigsPublic

router = APIRouter(prefix="/rigs", tags=["rigs"])


@router.get("", response_model=RigsPublic)
async def list_rigs(user: CurrentUser, live: Live) -> RigsPublic:
    """Each rig, whether this server can run it, its columns, units, defaults and setup schema."""
    data = []
    for rig in RIGS:
        engine = live.engines.get(rig)
        if engine is None:
            data.append(RigPublic(rig=rig, available=False, reason=live.unavailable.get(rig)))
            continue
        setup = engine.setup_model()
        data.append(RigPublic(rig=rig, available=True, columns=list(engine.columns), units=engine.units(setup),
                              defaults=setup.model_dump(mode="json"),
                              setup_schema=engine.setup_model.model_json_schema()))
    return RigsPublic(data=data, count=len(data))
