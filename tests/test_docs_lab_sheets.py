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


def test_the_api_docs_and_the_sheet_editor_link_to_it():
    assert "(lab-sheets.md)" in (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    page = (ROOT / "static" / "instructor.html").read_text(encoding="utf-8")
    validate = page.index('id="validate"')
    link = page.index('href="/docs/lab-sheets"')
    assert 0 < link - validate < 300  # beside the button
