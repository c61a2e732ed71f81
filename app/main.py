"""The app factory: compose settings, database, live sessions and routers."""

from __future__ import annotations

import asyncio
import gc
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI

from . import bootstrap, errors, logs, openapi, pages
from .db import Database
from .grading import Grading, benches
from .hardware_rigs.service import bind as bind_hardware
from .headers import SecurityHeaders
from .hosts import AllowedHosts
from .live.manager import LiveManager
from .login_sockets import LoginSockets
from .logins import Logins
from .routes import (
    auth,
    controllers,
    courses,
    hardware,
    lab_tools,
    labs,
    rigs,
    server,
    sessions,
    storage,
    submissions,
    users,
)
from .settings import Settings
from .viewer import routes as viewer_routes

API_PREFIX = "/api/v1"


def create_app(settings: Settings | None = None) -> FastAPI:
    """A DynoLab app; ``Settings()`` (the ``DYNOLAB_*`` environment) unless given."""
    settings = (settings or Settings()).resolved()
    db = Database(settings.db_url)
    live = LiveManager(settings, db, lab_locks=lambda lab_id: benches.lab_locks(db, lab_id),
                       hardware_bind=lambda rig_id, user: bind_hardware(db, rig_id, user,
                                                                        settings.rig_allowed_addresses))
    grading = Grading(settings, db)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        logs.install()  # here, not at import: uvicorn has configured its loggers by now
        await asyncio.to_thread(db.migrate)  # the schema at the code's head revision, from any earlier one
        await asyncio.to_thread(bootstrap.ensure_labs, db)
        if settings.demo:
            def demo():
                with db.session() as s:
                    return bootstrap.ensure_demo(s, settings.data_dir)
            accounts = await asyncio.to_thread(demo)
            if accounts:
                url = f"http://{settings.host}:{settings.port}/"
                print(bootstrap.demo_message(accounts, url, settings.data_dir), flush=True)
        await live.start()
        await grading.start()
        # Everything made so far lives as long as the server: keep it out of the collector's
        # full passes, which otherwise pause every stream for tens of milliseconds.
        gc.freeze()
        try:
            yield
        finally:
            await grading.stop()
            await live.stop()
            app.state.logins.close()
            db.dispose()

    # /docs is app.pages' (Swagger UI served from here, not a CDN); ReDoc would need a CDN too.
    app = FastAPI(title="DynoLab", version="1", lifespan=lifespan, docs_url=None, redoc_url=None,
                  description="Live sessions on simulated dynamometer rigs. SI units throughout.")
    app.state.settings = settings
    app.state.db = db
    app.state.live = live
    app.state.grading = grading
    app.state.logins = Logins(settings, db)
    app.state.sockets = LoginSockets()
    errors.install(app)
    openapi.install(app)
    app.add_middleware(SecurityHeaders)
    app.add_middleware(AllowedHosts, allowed=settings.allowed_hosts)  # outermost: checked first

    api = APIRouter(prefix=API_PREFIX)
    for module in (auth, users, rigs, hardware, sessions, controllers, server, storage, lab_tools, labs,
                   submissions, courses):
        api.include_router(module.router)
    app.include_router(api)
    app.include_router(pages.router)
    app.include_router(viewer_routes.router)
    return app
