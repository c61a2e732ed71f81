"""The house's layering: ``sim`` knows nothing of ``labs``, the web app or its
server; ``labs`` uses ``sim`` (and ``sandbox``) but never the web app;
``sandbox`` knows nothing of any of them."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = frozenset({"labs", "app", "fastapi", "viser", "uvicorn", "hardware", "sandbox"})
LABS_FORBIDDEN = frozenset({"app", "fastapi", "viser", "uvicorn", "hardware"})
#: The hardware layer uses sim's interface and its laws, never the labs or the web parts.
HARDWARE_FORBIDDEN = frozenset({"labs", "app", "fastapi", "viser", "uvicorn", "starlette"})
#: The sandbox knows nothing of the rest (labs and the app use it).
SANDBOX_FORBIDDEN = frozenset({"sim", "labs", "app", "fastapi", "viser", "uvicorn", "hardware"})


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(source: str, module: str, is_package: bool) -> set[str]:
    """Absolute names of every module an import statement in ``source`` names,
    relative imports resolved against ``module``."""
    package = module if is_package else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            names.add(target)
            names.update(f"{target}.{alias.name}" for alias in node.names)
    return names


def forbidden_in(names: set[str], forbidden: frozenset[str] = FORBIDDEN) -> set[str]:
    return {n for n in names if n.split(".")[0] in forbidden}


def test_the_checker_catches_what_it_should():
    assert forbidden_in(imported_modules("import fastapi.routing", "sim.x", False)) == {"fastapi.routing"}
    assert forbidden_in(imported_modules("from viser import ViserServer", "sim.x", False))
    # Two dots from a module of sim/ climbs out to the top level: that is ``app``.
    assert forbidden_in(imported_modules("from ..app import settings", "sim.x", False)) == {"app", "app.settings"}
    assert not forbidden_in(imported_modules("from ..scalar import sign", "sim.controllers.pid", False))
    assert not forbidden_in(imported_modules("import numpy as np\nimport application_helpers", "sim.x", False))


#: Each layer, what it may not import, and how many modules it has at least (so an empty glob cannot pass).
LAYERS = {"sim": (FORBIDDEN, 11), "labs": (LABS_FORBIDDEN, 5), "hardware": (HARDWARE_FORBIDDEN, 5),
          "sandbox": (SANDBOX_FORBIDDEN, 4)}


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_no_module_of_a_layer_imports_what_the_layer_may_not(package):
    forbidden, at_least = LAYERS[package]
    sources = sorted((ROOT / package).rglob("*.py"))
    assert len(sources) >= at_least
    offenders = {}
    for path in sources:
        names = imported_modules(path.read_text(encoding="utf-8"), module_name(path), path.name == "__init__.py")
        if bad := forbidden_in(names, forbidden):
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert offenders == {}


def test_the_layer_checks_would_see_an_offender():
    # labs may use sim, not the app; the hardware layer sim's laws, not the labs; the sandbox none of them.
    assert forbidden_in(imported_modules("from app.settings import Settings", "labs.x", False), LABS_FORBIDDEN)
    assert not forbidden_in(imported_modules("from sim import simulate", "labs.x", False), LABS_FORBIDDEN)
    assert forbidden_in(imported_modules("from labs import grade", "hardware.x", False), HARDWARE_FORBIDDEN)
    assert not forbidden_in(imported_modules("from sim.controllers import law", "hardware.x", False),
                            HARDWARE_FORBIDDEN)
    assert forbidden_in(imported_modules("from labs import grade", "sandbox.x", False), SANDBOX_FORBIDDEN)


@pytest.mark.parametrize("package", ["hardware", "sandbox", "sim"])
def test_importing_every_module_of_a_layer_loads_none_of_what_it_may_not(package):
    # A fresh interpreter: imports done lazily or by a dependency count too.
    forbidden = LAYERS[package][0]
    code = (
        "import importlib, json, pkgutil, sys\n"
        f"import {package}\n"
        f"for info in pkgutil.walk_packages({package}.__path__, '{package}.'):\n"
        "    importlib.import_module(info.name)\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {sorted(forbidden)!r})))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        pytest.fail(f"importing {package} failed:\n{result.stderr}")
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_the_app_reaches_the_hardware_layer_in_one_place():
    """Only app/live/hardware.py opens boards (and the CLI starts the emulator): every other part of the app
    drives a batch, whichever it is."""
    users = set()
    for path in sorted((ROOT / "app").rglob("*.py")):
        names = imported_modules(path.read_text(encoding="utf-8"), module_name(path), path.name == "__init__.py")
        if any(n == "hardware" or n.startswith("hardware.") for n in names):
            users.add(str(path.relative_to(ROOT)))
    assert users == {"app/live/hardware.py", "app/cli.py"}


def module_imports(source: str, module: str, is_package: bool, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that ``source`` imports, lazily or not: ``from . import x`` is module ``x``,
    not the package that holds it."""
    package = module if is_package else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name in modules)
        elif isinstance(node, ast.ImportFrom):
            target = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            subs = {f"{target}.{alias.name}" for alias in node.names} & modules
            found.update(subs or ({target} & modules))
    return found


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (or one importing itself), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1 or v in graph.get(v, ()):
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def import_graph(package: str) -> dict[str, set[str]]:
    paths = {module_name(p): p for p in sorted((ROOT / package).rglob("*.py"))}
    return {m: module_imports(p.read_text(encoding="utf-8"), m, p.name == "__init__.py", set(paths)) - {m}
            for m, p in paths.items()}


def test_the_circle_finder_finds_a_circle_and_only_one():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []
    # A lazy import inside a function is a circle too: the two modules cannot be read one before the other.
    source = "def parse():\n    from .schema import Reader\n"
    assert module_imports(source, "labs.sheet", False, {"labs.sheet", "labs.schema"}) == {"labs.schema"}
    assert module_imports("from . import metrics as MX", "labs.x", False, {"labs", "labs.metrics"}) == {"labs.metrics"}


@pytest.mark.parametrize("package", ["labs", "sim"])
def test_no_import_circle_within_a_layer(package):
    graph = import_graph(package)
    assert len(graph) >= LAYERS[package][1]
    assert circles(graph) == []


#: What each of the app's inner packages may import of the others: the live sessions are the bottom (they
#: know no grading, view, rig registry or route); grading reads a session and its recording, never the
#: manager that runs it; the routes compose them all, and nothing below imports a route.
APP_PACKAGES = ("app.grading", "app.live", "app.viewer", "app.hardware_rigs", "app.routes")
APP_MAY_IMPORT: dict[str, frozenset[str]] = {
    "app.live": frozenset(),
    "app.viewer": frozenset({"app.live"}),
    "app.hardware_rigs": frozenset({"app.live.hardware"}),
    "app.grading": frozenset({"app.live.session", "app.live.export"}),
    "app.routes": frozenset(APP_PACKAGES),
}


def _package_of(module: str) -> str | None:
    return next((p for p in APP_PACKAGES if module == p or module.startswith(p + ".")), None)


def app_offences(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """Module → the modules of another inner package it imports but may not."""
    out: dict[str, list[str]] = {}
    for module, deps in graph.items():
        home = _package_of(module)
        if home is None:
            continue
        allowed = APP_MAY_IMPORT[home]
        bad = sorted(d for d in deps if _package_of(d) not in (None, home)
                     and not any(d == a or d.startswith(a + ".") for a in allowed))
        if bad:
            out[module] = bad
    return out


def test_the_app_package_rule_sees_an_offender():
    assert app_offences({"app.grading.sheets": {"app.live.manager"}}) == {"app.grading.sheets": ["app.live.manager"]}
    assert app_offences({"app.live.manager": {"app.grading.benches"}}) == {"app.live.manager": ["app.grading.benches"]}
    assert app_offences({"app.grading.recording": {"app.live.session", "app.db"}}) == {}
    assert app_offences({"app.routes.sessions": {"app.live.export", "app.grading.benches"}}) == {}


def test_the_apps_inner_packages_import_each_other_only_as_the_rule_says():
    graph = import_graph("app")
    assert {_package_of(m) for m in graph} >= set(APP_PACKAGES)
    assert app_offences(graph) == {}


def test_no_import_circle_within_the_app():
    graph = import_graph("app")
    assert len(graph) >= 40
    assert circles(graph) == []


def private_reach_ins(source: str) -> list[str]:
    """``x._name`` where ``x`` is not ``self`` or ``cls``: another object's private attribute."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            found.append(f"{ast.unparse(node)} (line {node.lineno})")
    return found


def test_the_live_runner_reaches_into_no_other_objects_private_parts():
    """The backends, the runner and the manager talk through public methods given at construction (the code
    backend once called the manager's _turn, _halt, _run, _save and _event)."""
    assert private_reach_ins("m._turn(session)\nself._halt(s)\n") == ["m._turn (line 1)"]
    offenders = {str(p.relative_to(ROOT)): bad for p in sorted((ROOT / "app" / "live").glob("*.py"))
                 if (bad := private_reach_ins(p.read_text(encoding="utf-8")))}
    assert offenders == {}
