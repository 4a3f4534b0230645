"""The IPC 2020 HTN plan format, read line by line.

::

    ==>
    0 pick-up a
    1 stack a b
    root 2
    2 do-stack a b -> m-stack 0 1
    <==

Everything before ``==>`` is ignored (planners print logs there); blank lines are skipped; a
missing final ``<==`` (PANDA omits it) is a warning.  The writer side is
:func:`hddl.write_plan`.
"""

from __future__ import annotations

import os
from pathlib import Path

from .. import ast as A
from .. import codes
from ..diagnostics import Diagnostic, ParseError, Report, Severity
from ..source import Source, Span

__all__ = ["load_plan", "parse_plan"]


def _source(text_or_path: str | os.PathLike[str] | Source) -> Source:
    if isinstance(text_or_path, Source):
        return text_or_path
    if isinstance(text_or_path, os.PathLike):
        return Source.from_path(Path(text_or_path))
    if "\n" not in text_or_path and "==>" not in text_or_path and text_or_path.strip():
        try:
            p = Path(text_or_path)
            if p.is_file():
                return Source.from_path(p)
        except (OSError, ValueError):
            pass
    return Source(text_or_path)


def load_plan(text_or_path: str | os.PathLike[str] | Source) -> tuple[A.Plan | None, Report]:
    """Read a plan; never raises on bad input: the plan (``None`` if no ``==>``) and a report.

    >>> plan, report = load_plan("==>\\n0 noop\\nroot 0\\n")
    >>> len(plan), report.codes()
    (1, ['H022'])
    """
    src = _source(text_or_path)
    diags: list[Diagnostic] = []
    lines = src.text.split("\n")
    offsets: list[int] = []
    pos = 0
    for line in lines:
        offsets.append(pos)
        pos += len(line) + 1

    def span_at(ln: int, col: int, width: int) -> Span:
        start = offsets[ln] + col
        return src.span(start, start + max(width, 0))

    begin = next((i for i, line in enumerate(lines) if line.strip() == "==>"), None)
    if begin is None:
        diags.append(codes.make("H021", "no '==>' line: this is not an IPC 2020 plan", src.span(0, 0)))
        return None, Report(diags, {src.path or "<string>": src})

    steps: list[A.PlanStep] = []
    decomps: list[A.Decomposition] = []
    roots: list[int] = []
    seen: dict[int, Span] = {}
    closed = False
    first_offset = offsets[begin]
    last_end = first_offset + len(lines[begin])

    def words_of(line: str) -> list[tuple[int, str]]:
        out: list[tuple[int, str]] = []
        i = 0
        n = len(line)
        while i < n:
            while i < n and line[i].isspace():
                i += 1
            if i >= n:
                break
            j = i
            while j < n and not line[j].isspace():
                j += 1
            out.append((i, line[i:j]))
            i = j
        return out

    def as_id(ln: int, col: int, word: str, what: str) -> int | None:
        try:
            value = int(word)
            if value < 0:
                raise ValueError
            return value
        except ValueError:
            diags.append(
                codes.make("H020", f"expected {what} (a non-negative integer), found '{word}'",
                           span_at(ln, col, len(word)))
            )
            return None

    def claim(ident: int, ln: int, col: int, width: int) -> None:
        sp = span_at(ln, col, width)
        if ident in seen:
            diags.append(
                codes.make("H023", f"id {ident} is used twice (first at line {seen[ident].line})", sp)
            )
        else:
            seen[ident] = sp

    for ln in range(begin + 1, len(lines)):
        raw = lines[ln].rstrip("\r")
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped == "<==":
            closed = True
            last_end = offsets[ln] + len(raw)
            break
        words = words_of(raw)
        line_span = span_at(ln, words[0][0], len(raw.rstrip()) - words[0][0])
        last_end = offsets[ln] + len(raw)
        head_col, head = words[0]
        if head.lower() == "root":
            for col, w in words[1:]:
                ident = as_id(ln, col, w, "a root id")
                if ident is not None:
                    roots.append(ident)
            continue
        ident = as_id(ln, head_col, head, "a step id or 'root'")
        if ident is None:
            continue
        arrow = next((k for k, (_, w) in enumerate(words) if w == "->"), None)
        if arrow is None:
            if len(words) < 2:
                diags.append(
                    codes.make("H020", f"step {ident} has no action name", span_at(ln, head_col, len(head)))
                )
                continue
            claim(ident, ln, head_col, len(head))
            steps.append(A.PlanStep(ident, words[1][1], tuple(w for _, w in words[2:]), line_span))
            continue
        if arrow < 2:
            col = words[arrow][0]
            diags.append(codes.make("H020", f"decomposition {ident} has no task before '->'", span_at(ln, col, 2)))
            continue
        if arrow + 1 >= len(words):
            col = words[arrow][0]
            diags.append(
                codes.make("H020", f"decomposition {ident} names no method after '->'", span_at(ln, col, 2))
            )
            continue
        children: list[int] = []
        ok = True
        for col, w in words[arrow + 2 :]:
            child = as_id(ln, col, w, "a child id")
            if child is None:
                ok = False
            else:
                children.append(child)
        if not ok:
            continue
        claim(ident, ln, head_col, len(head))
        decomps.append(
            A.Decomposition(
                ident,
                words[1][1],
                tuple(w for _, w in words[2:arrow]),
                words[arrow + 1][1],
                tuple(children),
                line_span,
            )
        )
    if not closed:
        n = len(src.text)
        diags.append(
            codes.make("H022", "the plan has no closing '<==' line; read to the end of the text",
                       src.span(n, n))
        )
    plan = A.Plan(tuple(steps), tuple(roots), tuple(decomps), src.span(first_offset, last_end))
    return plan, Report(diags, {src.path or "<string>": src})


def parse_plan(text_or_path: str | os.PathLike[str] | Source) -> A.Plan:
    """Parse an IPC 2020 plan (text or path); :class:`hddl.ParseError` on errors.

    >>> p = parse_plan("==>\\n1 noop a\\nroot 0\\n0 task1 -> donothing 1\\n<==\\n")
    >>> p.actions, p.roots, p.decompositions[0].method
    ([('noop', ('a',))], (0,), 'donothing')
    """
    plan, report = load_plan(text_or_path)
    if plan is None or any(d.severity is Severity.ERROR for d in report):
        raise ParseError(report.diagnostics, report.sources)
    return plan
