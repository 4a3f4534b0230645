"""Comments in the AST: each ``;`` comment of a file attached to the declaration it belongs to
(before it, inside it, or after its end on its last line), to the file node before the first
declaration, or to ``trailing_comments`` after the last — so the writer can print them again."""

from __future__ import annotations

from typing import Any

from .. import ast as A
from ..source import Source
from .limits import EVERY, budget

__all__ = ["attach_comments"]


def _comment_text(raw: str) -> str:
    t = raw[1:]
    if t.startswith(" "):
        t = t[1:]
    return t.rstrip()


def _declarations(node: Any) -> list[Any]:
    if isinstance(node, A.Domain):
        decls: list[Any] = [*node.types, *node.predicates, *node.functions, *node.tasks,
                            *node.methods, *node.actions]
    elif isinstance(node, A.TaskAnnotations):
        decls = list(node.tasks)
    else:
        decls = []
    decls = [d for d in decls if d.span is not None]
    decls.sort(key=lambda d: d.span.start)
    return decls


def attach_comments(
    node: Any, comments: list[tuple[int, str]], source: Source, head_end: int, body_end: int
) -> None:
    """Give each declaration the comments before it (after the previous one ended), inside it
    and after its end on its last line; comments before the first ``(define`` head end go to
    the file node, those after the last declaration to ``trailing_comments``."""
    if not comments:
        return
    decls = _declarations(node)
    own: list[str] = []
    trailing: list[str] = []
    attached: dict[int, list[str]] = {}
    di = 0
    nd = len(decls)
    limits = budget()
    for c, (offset, raw) in enumerate(comments, 1):
        if limits is not None and not c % EVERY:
            limits.work(EVERY)
        text = _comment_text(raw)
        if offset < head_end or (
            not attached and di == 0 and source.line_col(offset)[0] == source.line_col(head_end)[0]
        ):
            own.append(text)
            continue
        while di < nd and decls[di].span.end <= offset:
            di += 1
        if di > 0:
            prev = decls[di - 1]
            if prev.span.end_line == source.line_col(offset)[0]:
                attached.setdefault(di - 1, []).append(text)
                continue
        if di < nd:
            attached.setdefault(di, []).append(text)
        elif decls or offset >= body_end:
            trailing.append(text)
        else:
            own.append(text)
    for idx, texts in attached.items():
        d = decls[idx]
        object.__setattr__(d, "comments", (*d.comments, *texts))
    if own:
        object.__setattr__(node, "comments", (*node.comments, *own))
    if trailing:
        if hasattr(node, "trailing_comments"):
            object.__setattr__(node, "trailing_comments", (*node.trailing_comments, *trailing))
        else:  # pragma: no cover - every file node has trailing_comments
            object.__setattr__(node, "comments", (*node.comments, *trailing))
