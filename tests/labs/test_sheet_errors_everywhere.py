"""Wherever an instructor gets a key wrong, the reader says so at that key: a property over every key the model
declares, tried on a task of each kind the built-in labs have (a value of the wrong type put in, a required key
taken out)."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import pytest
import yaml

import labs
from labs.builtin import LABS, sheet_path
from labs.schema import SHEET
from labs.schema_types import ListOf, Model, Named, OneKey, Sub, Type
from labs.yamlmarks import join

WRONG = [[]]  # of no declared type: not text, a number, a mapping, nor a list of any item type


def one_task_sheets() -> Iterator[tuple[str, dict[str, Any], str]]:
    """(name, front matter, body) of a sheet per built-in lab and task kind, with only that task (fast to read)."""
    for lab in LABS:
        front, body = sheet_path(lab).read_text(encoding="utf-8").split("\n---\n", 1)
        doc = yaml.safe_load(front.removeprefix("---\n"))
        kinds: set[str] = set()
        for task in doc["tasks"]:
            kind = next(iter(task["submit"]))
            if kind not in kinds:
                kinds.add(kind)
                yield f"{lab}/{task['id']}", {**doc, "tasks": [task]}, body


def sub_models(t: Type, value: Any, path: str) -> Iterator[tuple[Model, dict[str, Any], str]]:
    """The mappings below a value of type ``t``, each with its model and path."""
    if isinstance(t, Sub) and isinstance(value, dict):
        yield from keyed(t.model, value, path)
    elif isinstance(t, ListOf) and isinstance(value, list):
        for i, item in enumerate(value):
            yield from sub_models(t.item, item, join(path, i))
    elif isinstance(t, Named) and isinstance(value, dict):
        for name, item in value.items():
            yield from sub_models(t.item, item, join(path, str(name)))
    elif isinstance(t, OneKey) and isinstance(value, dict) and len(value) == 1:
        (form, inner), = value.items()
        if form in t.variants:
            yield from sub_models(t.variants[form].type, inner if inner is not None else {}, join(path, form))


def keyed(model: Model, data: dict[str, Any], path: str) -> Iterator[tuple[Model, dict[str, Any], str]]:
    yield model, data, path
    for k in model.keys:
        if k.name in data:
            yield from sub_models(k.type, data[k.name], join(path, k.name))


def at(doc: Any, path: str) -> Any:
    """The node at a dotted path, for changing it in place."""
    node = doc
    for part in path.replace("[", ".[").split("."):
        if part:
            node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    return node


def issues_of(doc: dict[str, Any], body: str) -> list[labs.SheetIssue]:
    text = "---\n" + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True) + "---\n" + body
    try:
        labs.parse_sheet(text, "s.md")
    except labs.SheetError as exc:
        return exc.issues
    return []


CASES = list(one_task_sheets())


@pytest.mark.parametrize("name,doc,body", CASES, ids=[c[0] for c in CASES])
def test_every_declared_key_reports_its_own_mistakes(name, doc, body):
    assert issues_of(doc, body) == []
    tried = 0
    for model, data, path in list(keyed(SHEET, doc, "")):
        for k in model.keys:
            kp = join(path, k.name)
            if k.name in data:
                broken = copy.deepcopy(doc)
                at(broken, path)[k.name] = WRONG
                fields = [i.field for i in issues_of(broken, body)]
                assert any(f == kp or f.startswith((kp + ".", kp + "[")) for f in fields), (kp, fields)
                tried += 1
            if k.required and k.name in data:
                broken = copy.deepcopy(doc)
                del at(broken, path)[k.name]
                fields = [i.field for i in issues_of(broken, body)]
                assert (kp if k.missing else path or "front matter") in fields, (kp, fields)
    assert tried >= 15
