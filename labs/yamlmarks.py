"""YAML with line numbers: every value of a document, and the line it sits on.

A sheet's errors must point at their line, and ``yaml.safe_load`` forgets
where a value came from. Composing the node tree keeps each node's mark; we
build the plain Python value from it ourselves and remember, for every
dotted path (``tasks[0].checks[1].at_most``), the line it starts on.
"""

from __future__ import annotations

from typing import Any

import yaml


class Located:
    """A parsed document and the line of each of its paths (1-based, in the whole file)."""

    def __init__(self, value: Any, lines: dict[str, int], first_line: int):
        self.value = value
        self.lines = lines
        self.first_line = first_line

    def line(self, path: str) -> int:
        """The line of ``path``, else of its nearest parent that has one."""
        while path:
            if path in self.lines:
                return self.lines[path]
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""
        return self.first_line


def join(parent: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def load(text: str, line_offset: int = 0) -> Located:
    """Parse one YAML document; raise ``yaml.YAMLError`` (with its mark) if it is not YAML."""
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
    finally:
        loader.dispose()
    lines: dict[str, int] = {}
    if node is None:
        return Located({}, lines, line_offset + 1)
    constructor = yaml.SafeLoader("")

    def build(n: yaml.Node, path: str) -> Any:
        lines.setdefault(path, n.start_mark.line + 1 + line_offset)
        if isinstance(n, yaml.MappingNode):
            out: dict[Any, Any] = {}
            for key_node, value_node in n.value:
                key = constructor.construct_object(key_node, deep=True)
                child = join(path, str(key))
                lines[child] = key_node.start_mark.line + 1 + line_offset
                out[key] = build(value_node, child)
            return out
        if isinstance(n, yaml.SequenceNode):
            return [build(item, join(path, i)) for i, item in enumerate(n.value)]
        return constructor.construct_object(n, deep=True)

    return Located(build(node, ""), lines, line_offset + 1)
