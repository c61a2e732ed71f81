"""docs/settings.md is what sim's declarations print: the reference cannot drift from the code."""

from pathlib import Path

from app.settings_doc import markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "settings.md"


def test_the_settings_reference_is_generated_from_the_declarations():
    assert DOC.read_text() == markdown() + "\n", "regenerate: dynolab settings --markdown > docs/settings.md"
