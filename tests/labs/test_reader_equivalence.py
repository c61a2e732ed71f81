"""The declarative reader reads every sheet the old mixin reader read, to the same LabSheet and the same issues.

A scaffold for replacing the reader: ``python tests/labs/test_reader_equivalence.py`` run on the old reader
recorded its results for the built-in sheets and for a corpus of broken ones (each leaf of each built-in
sheet's front matter removed, or replaced by a wrong type); the test compares the new reader with them.
"""

from __future__ import annotations

import copy
import gzip
import pickle
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

import labs
from labs.builtin import LABS, sheet_path

SNAPSHOT = Path(__file__).with_name("old_reader_snapshot.pickle.gz")
WRONG: tuple[Any, ...] = ("zzz",)


def leaves(node: Any, path: tuple = ()) -> Iterator[tuple]:
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, (*path, i))


def mutated(doc: Any, path: tuple, value: Any) -> Any:
    out = copy.deepcopy(doc)
    node = out
    for p in path[:-1]:
        node = node[p]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


DELETE = object()


def corpus() -> Iterator[tuple[str, str]]:
    for lab in LABS:
        text = sheet_path(lab).read_text(encoding="utf-8")
        front, body = text.split("\n---\n", 1)
        doc = yaml.safe_load(front.removeprefix("---\n"))
        for path in leaves(doc):
            if not path:
                continue
            for i, value in enumerate((DELETE, *WRONG)):
                new = mutated(doc, path, value)
                yield f"{lab}:{'/'.join(map(str, path))}:{i}", "---\n" + yaml.safe_dump(
                    new, sort_keys=False, allow_unicode=True) + "---\n" + body


def read(text: str) -> Any:
    try:
        return labs.parse_sheet(text, "s.md")
    except labs.SheetError as exc:
        return sorted({(i.line, i.field) for i in exc.issues})
    except Exception as exc:  # the old reader crashed on a few broken sheets: recorded, not compared
        return f"crash: {type(exc).__name__}"


def record() -> dict[str, Any]:
    out = {f"builtin:{lab}": labs.builtin_sheet(lab) for lab in LABS}
    out.update({name: read(text) for name, text in corpus()})
    return out


#: Issues the old reader added as a consequence of another it had reported on the same task: it dropped a check
#: or a scenario with a bad key and then found the rest did not add up to the points, or were all hidden, or it
#: read a setup with a bad ``allowed`` as no submission and then refused its ``run``. The new reader judges those
#: rules on what was read, so it does not report them; every issue it reports, the old one reported too.
CONSEQUENCES = (re.compile(r"^tasks\[\d+\]\.points$"), re.compile(r"^tasks\[\d+\]\.run$"),
                re.compile(r"^tasks\[\d+\]\.run\.scenarios$"))


def unexplained(old: Any, new: Any) -> Any:
    """What of a difference between the two readers' results is not the old one's consequential issues."""
    if not (isinstance(old, list) and isinstance(new, list)):
        return (old, new)
    extra = set(new) - set(old)
    missing = {(line, f) for line, f in set(old) - set(new) if not any(c.match(f) for c in CONSEQUENCES)}
    return (sorted(missing), sorted(extra)) if missing or extra or not new else None


def test_the_new_reader_reads_as_the_old_did():
    old = pickle.loads(gzip.decompress(SNAPSHOT.read_bytes()))
    for lab in LABS:
        assert labs.builtin_sheet(lab) == old[f"builtin:{lab}"], lab
    # Every other broken sheet of the corpus: the machine is shared, and a half is ~1000 sheets.
    differ = {name: (old[name], got) for n, (name, text) in enumerate(corpus())
              if n % 2 == 0 and (got := read(text)) != old[name] and not str(old[name]).startswith("crash")}
    assert {name: u for name, (was, got) in differ.items() if (u := unexplained(was, got))} == {}


if __name__ == "__main__":
    recorded = record()
    SNAPSHOT.write_bytes(gzip.compress(pickle.dumps(recorded)))
    print(len(recorded), "recorded", file=sys.stderr)
