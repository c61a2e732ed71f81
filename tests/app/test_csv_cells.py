"""A hostile name never becomes a spreadsheet formula: every CSV line is parsed as a reader parses it (issue 20, 4).

The old guard looked for ``=+-@`` after a raw comma, so ``a,"=1+1",b`` gave the cell ``=1+1``.
"""

from __future__ import annotations

import csv
import io
import re

import pytest

from app.grading.gradebook import as_csv
from app.grading.schemas import GradebookPublic, GradebookRow, GradebookTask
from app.spreadsheet import FORMULA_START, preamble_line

SERVER_SETTINGS = {"max_live_per_student": 1}
# Names a session accepts (one line of text): quotes, commas and each formula start.
NAMES = ['a,"=1+1",b', 'a,"=HYPERLINK(""http://x"")"', "=1+1", "+1", "-x", "@SUM(A1)", 'x",=2', '"', ",",
         'q,"+3","-4","@5"', 'o,"""=6"""']
# And what only other text (a board's message, an older recording) could hold.
CONTROL = ["tab\t=1", "cr\r=1", "lf\n=1", 'a,"\t=1"', 'a,"\r=1"', 'a,"\n@1"']


def _cells(lines):
    return [cell for row in csv.reader(io.StringIO("\n".join(lines), newline="")) for cell in row]


def _no_formula(cells):
    bad = [c for c in cells if c.startswith(FORMULA_START)]
    assert not bad, bad


@pytest.fixture
def student(sqlite_server):
    _, c = sqlite_server.user_client()
    yield c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


@pytest.mark.parametrize("name", NAMES)
def test_a_session_name_stays_one_cell_of_text(student, name):
    sid = student.post("/sessions", json={"rig": "fractional", "name": name}).json()["id"]
    text = student.get(f"/sessions/{sid}/recording.csv").text
    preamble = [line for line in text.splitlines() if line.startswith("#")]
    first = next(csv.reader(preamble[:1]))
    # The name is its own cell, whole, as the student typed it; no other cell came out of it.
    assert first == [f"# DynoLab recording of session {sid}", f"({name})"]
    _no_formula(_cells(preamble))
    student.delete(f"/sessions/{sid}")


@pytest.mark.parametrize("value", NAMES + CONTROL)
def test_a_preamble_line_parses_back_to_its_cells(value):
    line = preamble_line("label", value, "after")
    assert "\n" not in line and "\r" not in line, "a # line stays one line"
    cells = next(csv.reader([line]))
    assert cells[0] == "# label" and cells[-1] == "after" and len(cells) == 3
    _no_formula(cells)


def test_the_gradebook_csv_guards_every_cell():
    hostile = NAMES + CONTROL
    tasks = [GradebookTask(lab=n, task=n, max_points=1.0) for n in hostile[:3]]
    keys = [f"{t.lab}/{t.task}" for t in tasks]
    rows = [GradebookRow(student=n, points={k: -1.0 for k in keys}, total=-3.0, overridden=keys)
            for n in hostile]
    text = as_csv(GradebookPublic(course="c", tasks=tasks, rows=rows))
    parsed = list(csv.reader(io.StringIO(text, newline="")))
    assert len(parsed) == 2 + len(hostile)
    numbers = {"-1", "-3"}  # a negative number is a number, not a formula
    _no_formula([c for r in parsed for c in r if c not in numbers])
    # Each name is still its own row: control characters became spaces, a formula start got its "'".
    assert [r[0] for r in parsed[2:]] == [("'" + n) if n.startswith(FORMULA_START) else n
                                          for n in (re.sub(r"[\t\r\n]", " ", h) for h in hostile)]
