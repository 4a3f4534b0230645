"""A fast path for the flat forms that make up most of a big problem file.

``(:objects a b - t ...)`` and ``(:init (p a b) ...)`` are flat: names and one level of atoms.
Huge problem files (Minecraft: 4 MB) are almost only these, and the general LALR machinery costs
several microseconds per token there.  :func:`try_form` reads such a form straight from the
token list and builds exactly the nodes (with the same spans) the grammar would; anything it does
not recognise — a nested form, a numeric fluent ``(= (f) 1)``, a keyword, a stray symbol —
makes it return ``None`` and the form goes through the grammar, which stays the parser of record
(and reports any error).  ``tests/test_parse_fast.py`` proves the two give identical ASTs,
spans included, over the corpus.
"""

from __future__ import annotations

from bisect import bisect_right
from typing import TYPE_CHECKING, Any

from ..source import Span
from .limits import EVERY, budget
from .transform import _SET, Section, _Atom, _Const, _make_spanner, _new, _Parameter, _Var, new_span

if TYPE_CHECKING:  # pragma: no cover
    from .reader import _Reader

__all__ = ["try_form"]

_INF = 1 << 62  # past any offset

#: base token types that the grammar reads as a name where a name is expected
_NAMEISH_EXTRA = frozenset({"NUMBER"})


def try_form(reader: _Reader, i: int, j: int) -> Section | None:
    """The section of the form at tokens ``i..j`` if it is a flat ``:objects``/``:init``."""
    values = reader.tokens.values
    if j - i < 3 or values[i] != "(" or values[j - 1] != ")":
        return None
    kw = values[i + 1].lower()
    if kw == ":init":
        return _init(reader, i, j)
    if kw == ":objects":
        return _objects(reader, i, j)
    return None


def _classes(reader: _Reader) -> tuple[Any, frozenset[str]]:
    lexer = reader.lexer
    nameish = frozenset({"NAME", *lexer.word_keywords, *_NAMEISH_EXTRA})
    return lexer, nameish


def _init(reader: _Reader, i: int, j: int) -> Section | None:
    toks = reader.tokens
    values = toks.values
    starts = toks.starts
    lexer, nameish = _classes(reader)
    base_type = lexer.base_type
    cache = lexer.type_cache
    path = reader.source.path
    ls = reader.source._line_starts
    nls = len(ls)
    Atom, Const, Var = _Atom, _Const, _Var
    snew = _new
    sf, sl, sc, sel, sec, ss, se = _SET
    # the line of the current token, advanced as the tokens go (they are in text order)
    li = bisect_right(ls, starts[i])
    base = ls[li - 1]
    nxt = ls[li] if li < nls else _INF
    atoms: list[Any] = []
    k = i + 2
    end = j - 1
    # with limits in force, the tokens read are reported every EVERY (one compare per atom)
    limits = budget()
    mark = k
    due = _INF if limits is None else k + EVERY
    while k < end:
        if k >= due:
            assert limits is not None
            limits.work(k - mark)
            mark, due = k, k + EVERY
        if values[k] != "(":
            return None
        p = values[k + 1] if k + 1 < end else ")"
        pt = cache.get(p) or base_type(p)
        if pt not in nameish:
            return None
        s0 = starts[k]
        while s0 >= nxt:
            li += 1
            base = nxt
            nxt = ls[li] if li < nls else _INF
        l0 = li
        c0 = s0 - base + 1
        m = k + 2
        args: list[Any] = []
        while m < end:
            v = values[m]
            s = starts[m]
            while s >= nxt:
                li += 1
                base = nxt
                nxt = ls[li] if li < nls else _INF
            if v == ")":
                break
            t = cache.get(v) or base_type(v)
            e = s + len(v)
            # the span, as new_span builds it (inlined: this loop runs once per argument)
            o = snew(Span)
            sf(o, path)
            sl(o, li)
            sc(o, s - base + 1)
            sel(o, li)
            sec(o, e - base + 1)
            ss(o, s)
            se(o, e)
            if t in nameish:
                args.append(Const(v, o))
            elif t == "VAR":
                args.append(Var(v, o))
            else:
                return None
            m += 1
        else:
            return None
        e = starts[m] + 1
        atoms.append(Atom(p, tuple(args), new_span(path, l0, c0, li, e - base + 1, s0, e)))
        k = m + 1
    if limits is not None:
        limits.work(k - mark)
    span = _make_spanner(reader.source)
    s0 = starts[i]
    kw = starts[i + 1]
    return Section(
        "init",
        tuple(atoms),
        span(s0, starts[j - 1] + 1),
        span(kw, kw + len(values[i + 1])),
    )


def _objects(reader: _Reader, i: int, j: int) -> Section | None:
    toks = reader.tokens
    values = toks.values
    starts = toks.starts
    lexer, nameish = _classes(reader)
    base = lexer.base_type
    cache = lexer.type_cache
    span = _make_spanner(reader.source)
    Parameter = _Parameter
    out: list[Any] = []
    pending: list[int] = []
    k = i + 2
    end = j - 1
    limits = budget()
    mark = k
    due = _INF if limits is None else k + EVERY
    while k < end:
        if k >= due:
            assert limits is not None
            limits.work(k - mark)
            mark, due = k, k + EVERY
        v = values[k]
        t = cache.get(v) or base(v)
        if t in nameish:
            pending.append(k)
            k += 1
        elif t == "DASH":
            if not pending or k + 1 >= end:
                return None
            ty = values[k + 1]
            if (cache.get(ty) or base(ty)) not in nameish:
                return None  # (either ...) or an error: the grammar decides
            for q in pending:
                s = starts[q]
                out.append(Parameter(values[q], ty, span(s, s + len(values[q]))))
            pending = []
            k += 2
        else:
            return None
    if limits is not None:
        limits.work(k - mark)
    for q in pending:
        s = starts[q]
        out.append(Parameter(values[q], None, span(s, s + len(values[q]))))
    s0 = starts[i]
    kw = starts[i + 1]
    return Section(
        "objects",
        tuple(out),
        span(s0, starts[j - 1] + 1),
        span(kw, kw + len(values[i + 1])),
    )
