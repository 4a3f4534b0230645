"""Keeping a declaration or section whose body has a syntax error, so one mistake gives one
diagnostic.

When a top-level form — a ``(:task``, ``(:action`` or ``(:method`` declaration, or a section
such as ``(:types``, ``(:predicates``, ``(:objects``, ``(:init``, ``(:htn``, ``(:goal`` — does
not parse, the error is reported (by :mod:`hddl.parsing.core`, unchanged) and the form is
repaired on a copy of its tokens to keep it — a declaration's name, parameters and every part
that can be read, a section's every element that can be read — instead of dropping it, which
made every use of a declaration a false "not declared" (H115, H116) and its methods or actions
"unused" (H601, H602), and every use of a section's predicates, types or objects "undeclared"
(H114, H113, H118), beside the one real mistake.

A declaration with no name (``(:action :parameters ...)``) is read under a placeholder name
(:data:`UNNAMED`) with one H017 where the name is missing; :func:`name_unnamed` gives a task or
action the one name its uses show.

The repairs, tried in this order at the token where the parser stopped, the first that makes
the whole form parse being kept:

1. a ``)`` inserted before it, when the form is short of ``)`` (it was closed where the next
   top-level form starts): the one diagnostic then says which ``(`` is not closed, and replaces
   both the parser's message and the form's "missing ')'" (H003); or a keyword inserted when
   it is the only one accepted there that makes the form parse (a method's ``:task``, a task's
   ``:parameters`` left out);
2. a variable where only a name fits read as that name (``(:objects ?t1 - truck)``); the token
   left out (a stray word: ``banana``, an ``?x`` too many), or the word before it (a keyword
   with nothing after it);
3. the ``(`` left out with its ``)`` where a group is wrapped once too often (``((drop ?p))``),
   or around plain names where a name fits (``(:types a (b) - t)``);
4. the enclosing group left out: an element of a list (``(t1 t2)`` in an ordering) or, as a
   last resort, a whole part with its keyword (``:effect (or ...)``) — never the declaration.

If none makes the form parse, the one that gets furthest is taken and the next error is
repaired the same way, for at most :data:`MAX_ROUNDS` rounds.  A single repair is preferred to
several, repairs 1–3 (which lose nothing but the offending tokens) to 4, and dropping an element
to dropping a part; when nothing makes the form parse, the declaration is dropped as before.

The re-parses use :class:`~hddl.parsing.driver.Driver` (the same automaton as Lark's driver)
and report nothing; when the declaration is kept, each further mistake that a round got past is
reported as a syntax error of its own (one diagnostic per mistake), unless it is the token right
after the one repaired before (the same mistake seen again).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from .. import ast as A
from .. import codes
from .driver import NoParse
from .lexer import Block, Tokens
from .limits import Stop, budget

if TYPE_CHECKING:  # pragma: no cover
    from .reader import _Reader

__all__ = ["MAX_ROUNDS", "UNNAMED", "name_unnamed", "recover_declaration"]

#: a token of a repaired sequence: an original index, or (word, index it is inserted before)
Item = int | tuple[str, int]

#: repairs after one another (each after the furthest-reaching repair of the round before)
MAX_ROUNDS = 3
_DECLARATIONS = (":task", ":action", ":method")
#: every top-level form of a domain, problem or task file (its keyword after the "(")
_FORMS = frozenset((*_DECLARATIONS, ":requirements", ":types", ":constants", ":predicates",
                    ":functions", ":domain", ":objects", ":htn", ":init", ":goal", ":metric",
                    ":constraints"))


class _Attempt:
    """A repaired token sequence: original token indices, ``(word, k)`` for a word inserted
    before token ``k``; and how many synthetic ')' still close the form."""

    __slots__ = ("close", "extra_close", "extra_open", "inserted_at_error", "keyword", "seq")

    def __init__(self, seq: list[Item], close: int, inserted_at_error: bool = False, *,
                 keyword: bool = False, extra_close: int = -1, extra_open: int = -1) -> None:
        self.seq = seq
        self.close = close
        self.inserted_at_error = inserted_at_error
        #: a keyword was inserted (kept only when no other keyword fits there)
        self.keyword = keyword
        #: the original index of a ')' left out that closed the form early (-1: none)
        self.extra_close = extra_close
        #: the original index of a '(' left out that was never closed (-1: none)
        self.extra_open = extra_open


def recover_declaration(r: _Reader, i: int, j: int, rule: str, close: int) -> Any:
    """The declaration of the form at tokens ``i..j`` repaired as the module says, or None."""
    v = r.tokens.values
    if j - i < 3 or v[i] != "(" or v[i + 1].lower() not in _FORMS:
        return None
    k = r.last_error
    kind = v[i + 1].lower()
    if kind in _DECLARATIONS and k == i + 2 and (v[k] == "(" or v[k][:1] == ":"):
        return _unnamed(r, i, j, rule, close)
    # a declaration broken at its name has nothing to keep under it; a section (`:types`,
    # `:init`, ...) may be broken at its first element
    first = i + 3 if kind in _DECLARATIONS else i + 2
    if not (first <= k < j):
        return None
    error = r.diagnostics[-1] if r.diagnostics else None
    # one repair before several (each round reports a mistake of its own), and the repairs
    # of 1-3 (they keep every part) before those of 4
    # (drop_groups: 0 none, 1 an element of a list, 2 a whole part with its keyword too)
    for rounds, drop_groups in ((1, 0), (1, 1), (MAX_ROUNDS, 0), (MAX_ROUNDS, 2)):
        result = _search(r, i, j, k, rule, close, error, drop_groups, rounds)
        if result is not None:
            return result
    return None


#: the word a declaration without a name is parsed under (see :func:`name_unnamed`)
UNNAMED = "unnamed-{kind}-line-{line}"


def _unnamed(r: _Reader, i: int, j: int, rule: str, close: int) -> Any:
    """A declaration with no name (``(:action :parameters ...)``): its body parsed under the
    placeholder :data:`UNNAMED` (each mistake in it reported as usual), the parser's message
    replaced by one H017 where the name is missing.  :func:`name_unnamed` then gives it the
    name its uses show, when only one fits."""
    v = r.tokens.values
    k = i + 2
    kind = v[i + 1].lower()[1:]
    # the name is missing right after the keyword (on its line, where a reader looks for it)
    end = r.tokens.starts[i + 1] + len(v[i + 1])
    at = r.source.span(end, end)
    placeholder = UNNAMED.format(kind=kind, line=at.line)
    error = r.diagnostics[-1] if r.diagnostics else None
    start = _Attempt([i, i + 1, (placeholder, k), *range(k, j)], close)
    result = None
    for rounds, drop_groups in ((1, 0), (1, 1), (MAX_ROUNDS, 0), (MAX_ROUNDS, 2)):
        mark = len(r.diagnostics)
        result = _search(r, i, j, k, rule, close, None, drop_groups, rounds, start=start)
        if result is not None:
            break
        del r.diagnostics[mark:]
    if result is None:
        return None
    replacement = codes.make(
        "H017",
        f"the {kind} has no name: expected the {kind}'s name before '{v[k]}'",
        at,
        hint=f"write (:{kind} NAME {v[k]} ...)",
        context=error.context if error is not None else None,
    )
    idx = next((n for n, d in enumerate(r.diagnostics) if d is error), -1)
    if idx >= 0:
        r.diagnostics[idx] = replacement
    else:  # pragma: no cover - the parser reported the missing name before recovery
        r.diagnostics.append(replacement)
    r.unnamed.append((result, replacement))
    return result


def name_unnamed(domain: A.Domain, r: _Reader) -> A.Domain:
    """The domain with each declaration that had no name named by its uses, when exactly one
    name fits: a task by the one task name that methods decompose or use as a subtask, an action
    by the one subtask name, that nothing declares, with the same number of arguments as its
    parameters.  The H017 says which name it was read as; a method (nothing names it) and a
    task or action with no such name keep the placeholder, so the body is still checked and
    nothing else is reported because the declaration was dropped."""
    if not r.unnamed:
        return domain
    declared = {t.name for t in domain.tasks} | {a.name for a in domain.actions}
    uses: dict[str, set[int]] = {}
    heads: set[str] = set()
    for m in domain.methods:
        uses.setdefault(m.task, set()).add(len(m.task_args))
        heads.add(m.task)
        for st in m.network.subtasks:
            uses.setdefault(st.task, set()).add(len(st.args))
    open_names = {n: a for n, a in uses.items() if n not in declared}
    renamed: dict[int, str] = {}
    for node, diag in r.unnamed:
        if isinstance(node, A.Method):
            continue
        arity = len(node.parameters)
        fits = sorted(n for n, a in open_names.items() if a == {arity}
                      and (isinstance(node, A.Task) or n not in heads))
        if len(fits) != 1 or fits[0] in renamed.values():
            continue
        renamed[id(node)] = fits[0]
        what = "methods decompose or use" if isinstance(node, A.Task) else "methods use as a subtask"
        idx = next((n for n, d in enumerate(r.diagnostics) if d is diag), -1)
        if idx >= 0:
            r.diagnostics[idx] = replace(
                diag,
                message=f"{diag.message}; read as '{fits[0]}', the one {'task' if isinstance(node, A.Task) else 'action'} "
                f"with {arity} parameter(s) that {what} and nothing declares",
                hint=f"write (:{'task' if isinstance(node, A.Task) else 'action'} {fits[0]} ...)",
            )
    if not renamed:
        return domain

    def rename(decls: tuple[Any, ...]) -> tuple[Any, ...]:
        return tuple(replace(d, name=renamed[id(d)]) if id(d) in renamed else d for d in decls)

    return replace(domain, tasks=rename(domain.tasks), actions=rename(domain.actions))


def _search(r: _Reader, i: int, j: int, k: int, rule: str, close: int, error: Any,
            drop_groups: int, rounds: int, *, start: _Attempt | None = None) -> Any:
    current = start or _Attempt(list(range(i, j)), close)
    result, at, expected = _parse(r, i, j, rule, current)
    if start is not None and at == -1:
        return result
    if start is None and at != k - i:
        return None  # pragma: no cover - the driver stops where Lark's driver stopped
    if at < 0:
        return None
    #: the attempts that got further, each stopping at a mistake of its own
    further: list[tuple[_Attempt, int]] = []
    if start is not None:
        # the placeholder's attempt stops at a mistake of the body, which nothing reported yet
        further.append((current, _original(current, at)))
    for _ in range(rounds):
        best: tuple[int, int, _Attempt, set[str]] | None = None
        first = at < len(current.seq) and current.seq[at] == k
        candidates = _repairs(r, current, at, expected, first=first, drop_groups=drop_groups)
        fitting = [c for c in candidates if c.keyword and _fits(r, i, j, rule, c)]
        for candidate in candidates:
            if candidate.keyword and (len(fitting) != 1 or candidate is not fitting[0]):
                continue  # no keyword, or several would fit: which was meant is not known
            result, stop, accepts = _parse(r, i, j, rule, candidate)
            if stop == -1:
                _report(r, i, k, error, candidate)
                _report_extra(r, i, error, candidate)
                last = k
                for a, where in further:
                    # an error right after the one repaired before is that mistake again
                    # (`:parameters ?x)`: once ?x is left out, the ')' is unexpected)
                    if where > last + 1:
                        _report_next(r, i, j, rule, a)
                    last = where
                return result
            if stop < 0:
                continue
            reach = _original(candidate, stop)
            if reach > _original(current, at) and (best is None or reach > best[0]):
                best = (reach, stop, candidate, accepts)
        if best is None:
            return None
        reach, at, current, expected = best
        further.append((current, reach))
    return None


def _fits(r: _Reader, i: int, j: int, rule: str, a: _Attempt) -> bool:
    """Whether attempt ``a`` parses (what its callbacks report is not kept: only a test)."""
    mark = len(r.diagnostics)
    ok = _parse(r, i, j, rule, a)[1] == -1
    del r.diagnostics[mark:]
    return ok


def _report_next(r: _Reader, i: int, j: int, rule: str, a: _Attempt) -> None:
    """The diagnostic of the next mistake, where attempt ``a`` stops: Lark's driver parses it
    (for its parser state and expected tokens) and the reader words it as any syntax error."""
    from lark.exceptions import UnexpectedToken

    sub = _tokens(r, a)
    v, starts = r.tokens.values, r.tokens.starts
    close_at = starts[j - 1] + len(v[j - 1])
    mark = len(r.diagnostics)
    context = r.form_context(i)
    r.builder.context = context
    try:
        r.lark.parse(Block(sub, 0, len(sub.values), a.close, close_at), start=rule)  # type: ignore[arg-type]
    except UnexpectedToken as e:
        del r.diagnostics[mark:]
        r.syntax_error(e, Block(r.tokens, i, j, a.close, close_at), rule, context)
        return
    except Stop:
        raise  # a limit of the run: not a parse failure
    except Exception:  # pragma: no cover - the driver stopped here, so Lark's does too
        del r.diagnostics[mark:]
        return
    del r.diagnostics[mark:]  # pragma: no cover


def _original(a: _Attempt, pos: int) -> int:
    """The original index of position ``pos`` of an attempt (the end of the form past it)."""
    if pos >= len(a.seq):
        return _original(a, len(a.seq) - 1) + 1 if a.seq else 0
    x = a.seq[pos]
    return x if isinstance(x, int) else x[1]


def _value(v: list[str], x: Item) -> str:
    return v[x] if isinstance(x, int) else x[0]


def _repairs(r: _Reader, a: _Attempt, at: int, expected: set[str], *, first: bool,
             drop_groups: int) -> list[_Attempt]:
    v = r.tokens.values
    seq = a.seq
    if at >= len(seq):
        return []
    out: list[_Attempt] = []
    here = _value(v, seq[at])
    x = seq[at]
    if a.close > 0 and isinstance(x, int):
        out.append(_Attempt([*seq[:at], (")", x), *seq[at:]], a.close - 1, first))
    if isinstance(x, int):
        # a keyword left out (a method's `:task`, a task's `:parameters`, the `either` of a
        # type in parentheses): inserted where the parser accepts keywords, each tried (the
        # search keeps one only if it alone fits)
        words = r.lexer.colon_keywords
        for name in sorted(expected):
            word = words.get(name) or ("either" if name == "EITHER" else None)
            if word is not None:
                out.append(_Attempt([*seq[:at], (word, x), *seq[at:]], a.close, keyword=True))
    if isinstance(x, int) and here[:1] == "?" and len(here) > 1 and "NAME" in expected \
            and "VAR" not in expected:
        # a variable where only a name fits (`(:objects ?t1 - truck)`): the name it spells
        out.append(_Attempt([*seq[:at], (here[1:], x), *seq[at + 1 :]], a.close))
    if here not in ("(", ")"):
        out.append(_Attempt(seq[:at] + seq[at + 1 :], a.close))
    if here == "(" and a.close > 0 and isinstance(x, int):
        # a '(' too many where the form is short of a ')': the '(' is the mistake (one H001,
        # and no "missing ')'" beside it once it is left out)
        out.append(_Attempt(seq[:at] + seq[at + 1 :], a.close - 1, extra_open=x))
    if here == ")" and isinstance(x, int) and _depth_at(v, seq, at) == 0:
        # a ')' after the form's end (read with it because the file has one too many)
        out.append(_Attempt(seq[:at] + seq[at + 1 :], a.close, extra_close=x))
    if at > 2 and isinstance(seq[at - 1], int) and _value(v, seq[at - 1]) == ")" \
            and (_depth_at(v, seq, at) == 0 or _surplus(v, seq) > 0):
        # the form was closed before here, or it holds a ')' too many (it was read on past an
        # early close): the ')' just before is the one too many
        out.append(_Attempt(seq[: at - 1] + seq[at:], a.close, extra_close=seq[at - 1]))  # type: ignore[arg-type]
    if at > 3 and _value(v, seq[at - 1]) not in ("(", ")"):
        # the word before it (a keyword with nothing after it: `:effect )`)
        out.append(_Attempt(seq[: at - 1] + seq[at:], a.close))
    if here == "(" and at > 0 and _value(v, seq[at - 1]) == "(":
        m = _match(v, seq, at)
        if m is not None and m + 1 < len(seq) and _value(v, seq[m + 1]) == ")":
            # `((x ...))`: one pair too many (only then: unwrapping `(p ?x)` inside a list
            # would spill its words into the list around it)
            out.append(_Attempt([x for p, x in enumerate(seq) if p not in (at, m)], a.close))
    if here == "(" and "NAME" in expected:
        # a group of plain names where a name fits (`(:types a (b c) - t)`): its names
        m = _match(v, seq, at)
        inner = [_value(v, y) for y in seq[at + 1 : m]] if m is not None else []
        if inner and all(w not in ("(", ")") and w[0] not in "?:-" for w in inner):
            out.append(_Attempt([y for p, y in enumerate(seq) if p not in (at, m)], a.close))
    if drop_groups and here == "(":
        # the group that starts here (`(and)` where its keyword was left out)
        m = _match(v, seq, at)
        if m is not None and (drop_groups > 1 or _depth_at(v, seq, at) > 1):
            out.append(_Attempt(seq[:at] + seq[m + 1 :], a.close))
    g = _enclosing(v, seq, at)
    if g is not None and g > 0:
        m = _match(v, seq, g)
        if m is not None:
            if not drop_groups:
                return out
            lo = g
            if _depth_at(v, seq, g) == 1:
                if drop_groups < 2:
                    return out
                if _value(v, seq[g - 1])[:1] == ":":
                    lo = g - 1  # the whole part: its keyword too
            out.append(_Attempt(seq[:lo] + seq[m + 1 :], a.close))
    return out


def _surplus(v: list[str], seq: list[Item]) -> int:
    """How many more ')' than '(' the sequence holds."""
    words = [_value(v, x) for x in seq]
    return words.count(")") - words.count("(")


def _match(v: list[str], seq: list[Item], p: int) -> int | None:
    """The position of the ')' closing the '(' at position ``p``."""
    depth = 0
    for q in range(p, len(seq)):
        w = _value(v, seq[q])
        if w == "(":
            depth += 1
        elif w == ")":
            depth -= 1
            if depth == 0:
                return q
    return None


def _enclosing(v: list[str], seq: list[Item], p: int) -> int | None:
    """The position of the innermost '(' still open at position ``p``."""
    stack: list[int] = []
    for q in range(p):
        w = _value(v, seq[q])
        if w == "(":
            stack.append(q)
        elif w == ")" and stack:
            stack.pop()
    return stack[-1] if stack else None


def _depth_at(v: list[str], seq: list[Item], p: int) -> int:
    """How many '(' are open just before position ``p`` (1: directly in the declaration)."""
    depth = 0
    for q in range(p):
        w = _value(v, seq[q])
        if w == "(":
            depth += 1
        elif w == ")":
            depth -= 1
    return depth


def _parse(r: _Reader, i: int, j: int, rule: str, a: _Attempt) -> tuple[Any, int, set[str]]:
    """(the value, -1, ...) when the attempt parses, else (None, the position it stops at, the
    terminals accepted there); -2 when a callback failed on what a repair produced."""
    sub = _tokens(r, a)
    v, starts = r.tokens.values, r.tokens.starts
    close_at = starts[j - 1] + len(v[j - 1])
    mark = len(r.diagnostics)
    r.builder.context = r.form_context(i)
    limits = budget()
    try:
        driver = r.driver
        return driver.parse(Block(sub, 0, len(sub.values), a.close, close_at), rule), -1, set()
    except NoParse as e:
        del r.diagnostics[mark:]
        if limits is not None:  # a parse that stops is not reported by the driver: one repair
            limits.work(int(e.args[0]) + 1)
        return None, int(e.args[0]), driver.expected(e.args[1])
    except Stop:
        raise  # a limit of the run: not a repair that failed
    except Exception:  # a callback that cannot take what a repair produced: not this repair
        del r.diagnostics[mark:]
        if limits is not None:
            limits.work(len(sub.values))
        return None, -2, set()


def _tokens(r: _Reader, a: _Attempt) -> Tokens:
    v = r.tokens.values
    starts = r.tokens.starts
    values: list[str] = []
    offsets: list[int] = []
    for x in a.seq:
        if isinstance(x, int):
            values.append(v[x])
            offsets.append(starts[x])
        elif x[0] == ")":
            # an inserted ')' ends where the token before it ends, so the node it closes
            # spans exactly the text that was written
            prev = x[1] - 1
            values.append(")")
            offsets.append(starts[prev] + len(v[prev]) - 1)
        elif v[x[1]] == "?" + x[0]:  # a variable read as the name it spells
            values.append(x[0])
            offsets.append(starts[x[1]] + 1)
        else:  # an inserted keyword starts where the token after it starts
            values.append(x[0])
            offsets.append(starts[x[1]])
    return Tokens(values, offsets, [])


def _report_extra(r: _Reader, i: int, error: Any, a: _Attempt) -> None:
    """One H004 for a ')' that closed the form early: it replaces the parser's message about
    the token after it."""
    idx = next((n for n, d in enumerate(r.diagnostics) if d is error), -1)
    if a.extra_open >= 0 and idx >= 0 and error.span == r.span_of(a.extra_open):
        # the parser's "unexpected '('" is the one finding; the form's H003 goes when no
        # other ')' is missing
        scan = r.left_open.get(i)
        if a.close == 0 and scan is not None:
            r.diagnostics[:] = [d for d in r.diagnostics if d is not scan]
        return
    if a.extra_close < 0 or idx < 0:
        return
    v = r.tokens.values
    opened = r.span_of(i)
    what = f"({v[i + 1]}" + (f" {v[i + 2]}" if v[i + 1].lower() in _DECLARATIONS else "")
    after = all(not isinstance(y, int) or y < a.extra_close for y in a.seq)
    r.diagnostics[idx] = codes.make(
        "H004",
        f"extra ')' after the end of {what} opened at line {opened.line}, column {opened.column}"
        if after else
        f"extra ')': it closes {what} opened at line {opened.line}, column {opened.column}, "
        f"before the rest of it",
        r.span_of(a.extra_close),
        hint="remove this ')' (or add the '(' it was meant to close)",
        context=error.context,
    )


def _report(r: _Reader, i: int, k: int, error: Any, a: _Attempt) -> None:
    """One diagnostic for a missing ')': it replaces the parser's message at ``k`` and, when
    no other ')' is missing, the form's H003."""
    idx = next((n for n, d in enumerate(r.diagnostics) if d is error), -1)
    if not a.inserted_at_error or idx < 0:
        return
    v = r.tokens.values
    seq = a.seq
    pos = seq.index((")", k))
    g = _enclosing(v, seq, pos)
    if g is None:
        return
    opened = r.span_of(_original(a, g))
    head = _value(v, seq[g + 1]) if g + 1 < len(seq) else ""
    what = f"({head}" if head not in ("(", ")") else "("
    found = v[k]
    replacement = codes.make(
        "H003",
        f"missing ')' to close {what} opened at line {opened.line}, column {opened.column}, "
        f"before '{found}'",
        error.span,
        hint=f"add ')' before '{found}'",
        context=error.context,
    )
    r.diagnostics[idx] = replacement
    scan = r.left_open.get(i)
    if a.close == 0 and scan is not None:
        r.diagnostics[:] = [d for d in r.diagnostics if d is not scan]
