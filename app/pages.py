"""The browser pages: the lab bench and its static files.

Plain files from ``static/``, no build step. uPlot comes from the npm
registry (``npm ci`` at the repository root installs what
``package-lock.json`` pins) and is served from ``node_modules`` under
``/static/vendor/uplot/``; if it was never installed, that answer is a 503
that says so rather than a page that silently draws no plots.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, JSONResponse, RedirectResponse, Response

ROOT = Path(__file__).resolve().parents[1]
STATIC_DIR = ROOT / "static"
UPLOT_DIR = ROOT / "node_modules" / "uplot" / "dist"
UPLOT_FILES = {"uPlot.esm.js": "uPlot.esm.js", "uPlot.min.css": "uPlot.min.css"}

_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".ico": "image/x-icon",
}
# The pages are small and change with the code: revalidate rather than cache.
_HEADERS = {"Cache-Control": "no-cache", "X-Content-Type-Options": "nosniff"}

router = APIRouter(include_in_schema=False)


def _error(status: int, code: str, message: str) -> JSONResponse:
    return JSONResponse({"error": {"code": code, "message": message, "field": None}}, status_code=status)


def _file(path: Path) -> Response:
    return FileResponse(path, media_type=_TYPES.get(path.suffix, "application/octet-stream"), headers=_HEADERS)


@router.get("/")
def bench() -> Response:
    """The student's lab bench (it asks for a login when there is no session cookie)."""
    return _file(STATIC_DIR / "index.html")


@router.get("/lab")
def bench_alias() -> RedirectResponse:
    return RedirectResponse("/", status_code=307)


@router.get("/static/vendor/uplot/{name}")
def uplot(name: str) -> Response:
    """uPlot as installed from npm; 503 with the fix if ``npm ci`` was not run."""
    if name not in UPLOT_FILES:
        return _error(404, "not_found", f"No vendored file {name!r}.")
    path = UPLOT_DIR / UPLOT_FILES[name]
    if not path.is_file():
        return _error(503, "vendor_missing",
                      "uPlot is not installed: run `npm ci` in the repository root (see README).")
    return _file(path)


@router.get("/static/{path:path}")
def static_file(path: str) -> Response:
    """A file of ``static/``; nothing outside it."""
    target = (STATIC_DIR / path).resolve()
    if not target.is_relative_to(STATIC_DIR) or not target.is_file() or target.suffix not in _TYPES:
        return _error(404, "not_found", f"No page file {path!r}.")
    return _file(target)
