"""docs/lab-sheets.md is what the sheet model and the registries print: the format reference cannot drift from the
reader, and an instructor finds it from the sheet editor."""

from pathlib import Path

import labs
from app.cli import main
from labs.schema import SHEET
from labs.sheet_doc import EXAMPLE, markdown

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "lab-sheets.md"


def test_the_lab_sheet_reference_is_generated_from_the_model():
    assert DOC.read_text(encoding="utf-8") == markdown() + "\n", \
        "regenerate: dynolab lab-sheets > docs/lab-sheets.md"


def test_the_cli_prints_it(capsys):
    assert main(["lab-sheets"]) == 0
    assert capsys.readouterr().out == markdown() + "\n"


def test_it_names_every_key_metric_and_truth_and_its_example_is_a_good_sheet():
    text = markdown()
    assert all(f"| `{k.name}` |" in text for k in SHEET.keys)
    assert all(f"| `{name}` |" in text for name in (*labs.metrics.METRICS, *labs.metrics.TRUTHS))
    sheet = labs.parse_sheet(EXAMPLE)
    assert [t.kind for t in sheet.tasks] == ["answer", "setup"]


def test_its_example_is_explained_piece_by_piece_by_the_names_it_uses():
    text = markdown()
    section = text.split("## The example, piece by piece")[1].split("## Keys")[0]
    for part in ("Checks", "Metrics", "Truths", "Scenarios", "Specs"):
        assert f"**{part}.**" in section, part
    sheet = labs.parse_sheet(EXAMPLE)
    checks = [c for t in sheet.tasks for c in t.checks]
    specs = {s.name for t in sheet.tasks for s in t.specs}
    named = {c.metric for c in checks} | {c.truth for c in checks if c.truth} | specs
    assert {"answer", "motor_gain", "overshoot"} <= named  # the example has a truth and a spec to explain
    assert [n for n in sorted(named) if f"`{n}`" not in section] == []
    # The feedback sentence quoted is the grader's own for the example's overshoot check.
    assert '"Overshoot 12.1 % — 9.5 % ± 1.5 % asked (the 5 rad/s step)"' in section


def test_the_api_docs_and_the_sheet_editor_link_to_it():
    assert "(lab-sheets.md)" in (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    page = (ROOT / "static" / "instructor.html").read_text(encoding="utf-8")
    validate = page.index('id="validate"')
    link = page.index('href="/docs/lab-sheets"')
    assert 0 < link - validate < 300  # beside the button
