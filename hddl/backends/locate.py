"""Best-effort locations for messages of external tools that name a declaration but no line:
``Method m-drive task fly does not exist.`` is placed on the line of ``(:method m-drive``.
"""

from __future__ import annotations

import re

from ..source import Source, Span

__all__ = ["declaration_span", "line_span"]

_KIND = {"task": ("task", "action"), "action": ("action",), "method": ("method",), "predicate": ("predicates",)}


def line_span(src: Source | None, file: str | None, line: int) -> Span:
    """A span covering the (non-blank part of the) given line."""
    if src is None:
        return Span(file, line, 1, line, 1)
    text = src.line_text(line)
    start = len(text) - len(text.lstrip()) + 1
    return Span(file, line, start, line, max(start + 1, len(text.rstrip()) + 1))


def declaration_span(src: Source | None, file: str | None, kind: str, name: str) -> Span | None:
    """The span of ``(:<kind> name`` in the source, or None.

    `kind` is ``task`` (tasks and actions: PANDA calls both tasks), ``action`` or ``method``.
    """
    if src is None:
        return None
    for k in _KIND.get(kind.lower(), (kind.lower(),)):
        if k == "predicates":
            continue
        m = re.search(r"\(\s*:" + k + r"\s+" + re.escape(name) + r"(?=[\s()])", src.text, re.IGNORECASE)
        if m:
            start = m.start()
            return src.span(start, m.end())
    return None
