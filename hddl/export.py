"""JSON export of AST nodes.

:func:`to_dict` turns any node of :mod:`hddl.ast` (or a tuple of them) into plain JSON-able
data: each node becomes a dict with ``"kind"`` (the class name) first, then its fields in
declaration order; tuples become lists; spans are left out unless ``spans=True``; comments are
kept where a node has some (``comments=False`` drops them).

>>> import hddl
>>> d = hddl.parse_domain("(define (domain d) (:predicates (on ?a ?b)))")
>>> to_dict(d.predicates[0])
{'kind': 'Predicate', 'name': 'on', 'parameters': [{'kind': 'Parameter', 'name': '?a', 'type': None}, {'kind': 'Parameter', 'name': '?b', 'type': None}]}
>>> print(to_json(d.predicates[0].parameters[0], indent=None))
{"kind": "Parameter", "name": "?a", "type": null}
"""

from __future__ import annotations

import dataclasses
import json
from functools import cache
from typing import Any

from .source import Span

__all__ = ["span_dict", "to_dict", "to_json"]


def span_dict(span: Span) -> dict[str, Any]:
    """A span as a dict (file, line, column, end_line, end_column, start, end)."""
    return {
        "file": span.file,
        "line": span.line,
        "column": span.column,
        "end_line": span.end_line,
        "end_column": span.end_column,
        "start": span.start,
        "end": span.end,
    }


@cache
def _fields(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def to_dict(node: Any, *, spans: bool = False, comments: bool = True) -> Any:
    """JSON-able data for a node, a tuple/list of nodes, or a scalar."""
    if node is None or isinstance(node, (str, int, float, bool)):
        return node
    if isinstance(node, (tuple, list)):
        return [to_dict(x, spans=spans, comments=comments) for x in node]
    if isinstance(node, Span):
        return span_dict(node)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        out: dict[str, Any] = {"kind": type(node).__name__}
        for name in _fields(type(node)):
            value = getattr(node, name)
            if name == "span" or name.endswith("_span"):
                if spans and value is not None:
                    out[name] = span_dict(value)
                continue
            if name in ("comments", "trailing_comments"):
                if comments and value:
                    out[name] = list(value)
                continue
            out[name] = to_dict(value, spans=spans, comments=comments)
        return out
    if isinstance(node, dict):
        return {str(k): to_dict(v, spans=spans, comments=comments) for k, v in node.items()}
    raise TypeError(f"cannot export {type(node).__name__} to JSON")


def to_json(node: Any, indent: int | None = 2, *, spans: bool = False, comments: bool = True) -> str:
    """:func:`to_dict` as a JSON string."""
    return json.dumps(to_dict(node, spans=spans, comments=comments), indent=indent, ensure_ascii=False)
