"""The bench's page and static files (app/pages.py): served plainly, nothing outside static/,
and a 503 that says what to run when uPlot was never installed."""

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
    if not (pages.UPLOT_DIR / "uPlot.esm.js").is_file():
        pytest.fail("uPlot is not installed: the set-up runs `npm ci` (make test does)")
    r = client.get("/static/vendor/uplot/uPlot.esm.js")
    assert r.status_code == 200 and "export" in r.text
    assert client.get("/static/vendor/uplot/uPlot.min.css").status_code == 200
    assert client.get("/static/vendor/uplot/other.js").status_code == 404


def test_missing_uplot_is_a_503_saying_what_to_run(client, monkeypatch, tmp_path):
    monkeypatch.setattr(pages, "UPLOT_DIR", tmp_path)
    r = client.get("/static/vendor/uplot/uPlot.esm.js")
    assert r.status_code == 503
    body = r.json()["error"]
    assert body["code"] == "vendor_missing" and "npm ci" in body["message"]


def test_one_oz_in_conversion_on_the_page():
    """The load cell is converted to oz-in in exactly one function of the page's code."""
    js = {p.name: p.read_text() for p in (pages.STATIC_DIR / "js").glob("*.js")}
    defining = [name for name, text in js.items() if "7.0616" in text]
    assert defining == ["units.js"]
    assert sum(text.count("function loadcellTorqueOzIn") for text in js.values()) == 1
