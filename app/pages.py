"""The browser pages: the lab bench, the labs beside it, the instructor's page, and their static files.

Plain files from ``static/``, no build step. uPlot comes from the npm
registry (``npm ci`` at the repository root installs what
``package-lock.json`` pins) and is served from ``node_modules`` under
``/static/vendor/uplot/`` (marked, the lab sheets' Markdown renderer, under
``/static/vendor/marked/``); if it was never installed, that answer is a 503
that says so rather than a page that silently draws no plots. Swagger UI
for ``/docs`` comes the same way (``/static/vendor/swagger-ui/``), so the
API's page works on a machine without internet, where FastAPI's default
would fetch it from a CDN.

CodeMirror 6, the instructor's sheet editor, is many small ES modules that
import each other by bare name (``import … from "@codemirror/state"``): the
instructor page carries an import map, written here from :data:`ESM`, that
resolves each name to ``/static/vendor/esm/<name>.js`` (still no bundler);
missing, they are a 503 too and the page edits in a plain textarea.
"""

from __future__ import annotations

import json
from pathlib import Path

from fastapi import APIRouter
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response

ROOT = Path(__file__).resolve().parents[1]
STATIC_DIR = ROOT / "static"
VENDOR = {
    # name in the URL: (where npm puts it, the files served, what it is for)
    "uplot": (ROOT / "node_modules" / "uplot" / "dist", {"uPlot.esm.js", "uPlot.min.css"}, "uPlot"),
    # The lab pages render a sheet's Markdown in the browser (the API gives Markdown); raw HTML is escaped.
    "marked": (ROOT / "node_modules" / "marked" / "lib", {"marked.esm.js"}, "marked"),
    "swagger-ui": (ROOT / "node_modules" / "swagger-ui-dist",
                   {"swagger-ui-bundle.js", "swagger-ui.css", "favicon-32x32.png"}, "Swagger UI"),
}
SWAGGER = "/static/vendor/swagger-ui"
#: Every package of the sheet editor's module graph (package.json names the six the page imports; npm brings the
#: rest), each with its entry file under node_modules/<name>/. A test walks the files' imports: none is left out.
ESM = {
    **{f"@codemirror/{name}": "dist/index.js" for name in (
        "state", "view", "language", "commands", "lang-yaml", "lang-markdown",
        # lang-markdown highlights HTML and the code blocks' CSS and JavaScript; those bring autocomplete
        "lang-html", "lang-css", "lang-javascript", "autocomplete", "streamparser")},
    **{f"@lezer/{name}": "dist/index.js" for name in (
        "common", "highlight", "lr", "yaml", "markdown", "html", "css", "javascript")},
    "@marijn/find-cluster-break": "src/index.js",
    "crelt": "index.js",
    "style-mod": "src/style-mod.js",
    "w3c-keyname": "index.js",
}
ESM_URL = "/static/vendor/esm"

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


@router.get("/labs")
def lab_list() -> Response:
    """The labs published to the student's course."""
    return _file(STATIC_DIR / "labs.html")


@router.get("/labs/{lab_id}")
def lab_page(lab_id: str) -> Response:
    """One lab's sheet beside the student's rig for it (the page reads the lab id from its address)."""
    return _file(STATIC_DIR / "lab.html")


def import_map() -> str:
    """The ``<script type="importmap">`` that lets the page's modules import CodeMirror's packages by name."""
    imports = {name: f"{ESM_URL}/{name}.js" for name in ESM}
    return f'<script type="importmap">{json.dumps({"imports": imports}, indent=1)}</script>'


#: Where instructor.html takes the import map (a page without it just edits in its textarea).
IMPORT_MAP_SLOT = "<!-- import map: app/pages.py -->"


@router.get("/instructor")
def instructor_page() -> Response:
    """The instructor's page: roster, lab sheets, gradebook, sessions (the API refuses it to students)."""
    html = (STATIC_DIR / "instructor.html").read_text(encoding="utf-8").replace(IMPORT_MAP_SLOT, import_map())
    return HTMLResponse(html, headers=_HEADERS)


@router.get("/docs")
def api_docs() -> Response:
    """Swagger UI for /openapi.json, its files served from here rather than a CDN."""
    return get_swagger_ui_html(openapi_url="/openapi.json", title="DynoLab API",
                               swagger_js_url=f"{SWAGGER}/swagger-ui-bundle.js",
                               swagger_css_url=f"{SWAGGER}/swagger-ui.css",
                               swagger_favicon_url=f"{SWAGGER}/favicon-32x32.png")


@router.get("/docs/lab-sheets")
def lab_sheet_reference() -> Response:
    """docs/lab-sheets.md rendered: the sheet format the instructor's editor links to beside Validate."""
    return _file(STATIC_DIR / "reference.html")


#: The generated references (docs/), served as their Markdown for the reference page and its links.
REFERENCES = {"lab-sheets", "settings"}


@router.get("/docs/{name}.md")
def reference_source(name: str) -> Response:
    if name not in REFERENCES:
        return _error(404, "not_found", f"No reference {name}.md.")
    return FileResponse(ROOT / "docs" / f"{name}.md", media_type="text/markdown; charset=utf-8", headers=_HEADERS)


# Before the route below: a scoped name ("@codemirror/state.js") has a slash in it.
@router.get(ESM_URL + "/{name:path}")
def esm_module(name: str) -> Response:
    """One package of the sheet editor's module graph; 503 with the fix if ``npm ci`` was not run."""
    package = name.removesuffix(".js")
    if not name.endswith(".js") or package not in ESM:
        return _error(404, "not_found", f"No vendored module {name}.")
    path = ROOT / "node_modules" / package / ESM[package]
    if not path.is_file():
        return _error(503, "vendor_missing", "CodeMirror (the sheet editor) is not installed: "
                                             "run `npm ci` in the repository root (see README).")
    return _file(path)


@router.get("/static/vendor/{package}/{name}")
def vendored(package: str, name: str) -> Response:
    """A file of an npm package (uPlot, Swagger UI); 503 with the fix if ``npm ci`` was not run."""
    if package not in VENDOR or name not in VENDOR[package][1]:
        return _error(404, "not_found", f"No vendored file {package}/{name}.")
    directory, _, what = VENDOR[package]
    path = directory / name
    if not path.is_file():
        return _error(503, "vendor_missing",
                      f"{what} is not installed: run `npm ci` in the repository root (see README).")
    return _file(path)


@router.get("/static/{path:path}")
def static_file(path: str) -> Response:
    """A file of ``static/``; nothing outside it."""
    target = (STATIC_DIR / path).resolve()
    if not target.is_relative_to(STATIC_DIR) or not target.is_file() or target.suffix not in _TYPES:
        return _error(404, "not_found", f"No page file {path!r}.")
    return _file(target)
