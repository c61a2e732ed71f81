"""The kinds of rig a session can run on: every setting of each, as sim declares it."""

from __future__ import annotations

from fastapi import APIRouter

from sim.settings import nest

from ..deps import CurrentUser, Live, SettingsDep
from ..live.setup_schema import setup_schema
from ..schemas import RigPublic, RigsPublic, setup_component

router = APIRouter(prefix="/rigs", tags=["rigs"])


@router.get("", response_model=RigsPublic)
async def list_rigs(user: CurrentUser, live: Live, settings: SettingsDep) -> RigsPublic:
    """Each rig: its names, its columns and units, its settings (defaults, ranges, units, labels, when each applies)."""
    data = []
    for kind in live.kinds.values():
        defaults = kind.settings.defaults()
        loop = kind.settings.loop_unit_of(defaults)
        data.append(RigPublic(rig=kind.name, name=kind.short_name, title=kind.title,
                              columns=list(kind.columns), units=kind.column_units(defaults),
                              column_units=dict(kind.units),
                              defaults=nest(defaults), settings=[s.describe(loop) for s in kind.settings],
                              loop_unit=kind.settings.loop_unit.describe(),
                              setup_schema=setup_schema(kind, setup_component(kind.name),
                                                         settings.min_sample_period_s)))
    return RigsPublic(data=data, count=len(data))
