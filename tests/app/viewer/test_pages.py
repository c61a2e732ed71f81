"""The bench's page and static files (app/pages.py): served plainly, nothing outside static/,
a 503 that says what to run when uPlot was never installed, and /docs with no CDN."""

import json
import re

import httpx
import pytest

from app import pages


@pytest.fixture(scope="module")
def client(sqlite_server):
    with httpx.Client(base_url=sqlite_server.base_url, timeout=20.0) as c:
        yield c


def test_bench_page_is_served_at_the_root(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/static/js/main.js">' in r.text
    assert client.get("/lab", follow_redirects=False).status_code == 307


#: Each page and the module that builds it.
PAGES = {"/": "main.js", "/labs": "labs.js", "/labs/system_id": "lab.js", "/instructor": "instructor.js",
         "/docs/lab-sheets": "reference.js"}


@pytest.mark.parametrize("path", PAGES)
def test_every_page_leaves_its_top_bar_to_page_js(client, path):
    """One top bar for every page: page.js's topBar() fills the page's empty header; no page types its own."""
    html = client.get(path).text
    assert html.count('<header class="topbar">') == 1
    for piece in ("<h1>DynoLab</h1>", 'id="nav"', 'id="who"', 'id="logout"', 'id="messages"'):
        assert piece not in html, (path, piece)
    assert "topBar();" in (pages.STATIC_DIR / "js" / PAGES[path]).read_text()


@pytest.mark.parametrize("path, kind", [("js/main.js", "text/javascript"), ("css/bench.css", "text/css"),
                                        ("js/units.js", "text/javascript")])
def test_static_files_have_their_types(client, path, kind):
    r = client.get(f"/static/{path}")
    assert r.status_code == 200 and r.headers["content-type"].startswith(kind)


@pytest.mark.parametrize("path", ["../app/main.py", "..%2Fapp%2Fmain.py", "nope.js", "js", "../pyproject.toml"])
def test_nothing_outside_static_and_no_directories(client, path):
    r = client.get(f"/static/{path}")
    assert r.status_code == 404
    assert r.json()["error"]["code"] == "not_found"


def test_uplot_comes_from_node_modules(client):
    if not (pages.VENDOR["uplot"][0] / "uPlot.esm.js").is_file():
        pytest.fail("uPlot is not installed: the set-up runs `npm ci` (make test does)")
    r = client.get("/static/vendor/uplot/uPlot.esm.js")
    assert r.status_code == 200 and "export" in r.text
    assert client.get("/static/vendor/uplot/uPlot.min.css").status_code == 200
    assert client.get("/static/vendor/uplot/other.js").status_code == 404


def test_missing_uplot_is_a_503_saying_what_to_run(client, monkeypatch, tmp_path):
    monkeypatch.setitem(pages.VENDOR, "uplot", (tmp_path, *pages.VENDOR["uplot"][1:]))
    r = client.get("/static/vendor/uplot/uPlot.esm.js")
    assert r.status_code == 503
    body = r.json()["error"]
    assert body["code"] == "vendor_missing" and "npm ci" in body["message"]


def test_docs_page_loads_swagger_ui_from_this_server(client):
    page = client.get("/docs")
    assert page.status_code == 200 and "SwaggerUIBundle" in page.text
    urls = re.findall(r"""(?:src|href)=["']([^"']+)["']|url: *'([^']+)'""", page.text)
    urls = [a or b for a, b in urls]
    assert urls and all(u.startswith("/") for u in urls), urls
    for name, kind in (("swagger-ui-bundle.js", "text/javascript"), ("swagger-ui.css", "text/css"),
                       ("favicon-32x32.png", "image/png")):
        r = client.get(f"/static/vendor/swagger-ui/{name}")
        assert r.status_code == 200 and r.headers["content-type"].startswith(kind), name
    assert client.get("/static/vendor/swagger-ui/index.html").status_code == 404
    assert client.get("/redoc").status_code == 404  # ReDoc would come from a CDN


def test_one_oz_in_conversion_on_the_page():
    """The load cell is converted to oz-in in exactly one function of the page's code."""
    js = {p.name: p.read_text() for p in (pages.STATIC_DIR / "js").glob("*.js")}
    defining = [name for name, text in js.items() if "7.0616" in text]
    assert defining == ["units.js"]
    assert sum(text.count("function loadcellTorqueOzIn") for text in js.values()) == 1


#: A static import or re-export's module name: CodeMirror's files have one such statement a line.
IMPORT = re.compile(r"""^\s*(?:import|export)\s+(?:[^'";()=]*?\bfrom\s*)?['"]([^'"]+)['"]""", re.M)


def test_the_sheet_editor_imports_codemirror_by_the_import_map_on_the_instructor_page(client):
    html = client.get("/instructor").text
    found = re.search(r'<script type="importmap">(.*?)</script>', html, re.S)
    assert found and pages.IMPORT_MAP_SLOT not in html
    imports = json.loads(found.group(1))["imports"]
    assert set(imports) == set(pages.ESM)
    # Before the page's module: an import map after it would not be used.
    assert html.index('type="importmap"') < html.index('src="/static/js/instructor.js"')
    for name in ("@codemirror/view", "@lezer/yaml", "style-mod"):
        r = client.get(imports[name])
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript"), name
        assert "export" in r.text
    assert client.get("/static/vendor/esm/left-pad.js").status_code == 404
    assert client.get("/static/vendor/esm/@codemirror/view").status_code == 404


def test_every_module_the_editor_reaches_is_in_the_import_map():
    """Walk the imports from cmeditor.js through node_modules: a package an upgrade adds to the graph must be added
    to pages.ESM, or the editor would fail to load in the browser (and fall back to the textarea)."""
    if not all((pages.ROOT / "node_modules" / name / entry).is_file() for name, entry in pages.ESM.items()):
        pytest.fail("CodeMirror is not installed: the set-up runs `npm ci` (make test does)")
    seen: set[str] = set()
    todo = IMPORT.findall((pages.STATIC_DIR / "js" / "cmeditor.js").read_text())
    assert "@codemirror/lang-yaml" in todo  # the pattern does read the editor's imports
    while todo:
        name = todo.pop()
        assert name in pages.ESM, f"{name} is imported but not served: add it to app/pages.py ESM"
        if name in seen:
            continue
        seen.add(name)
        todo += IMPORT.findall((pages.ROOT / "node_modules" / name / pages.ESM[name]).read_text())
    assert seen == set(pages.ESM), set(pages.ESM) - seen  # nor is anything served that nothing imports


def test_missing_codemirror_is_a_503_saying_what_to_run(client, monkeypatch):
    monkeypatch.setitem(pages.ESM, "@codemirror/view", "not-installed.js")
    r = client.get("/static/vendor/esm/@codemirror/view.js")
    assert r.status_code == 503
    body = r.json()["error"]
    assert body["code"] == "vendor_missing" and "CodeMirror" in body["message"] and "npm ci" in body["message"]
