"""The reader of one file: split the tokens into top-level forms, parse each, recover, assemble.

:func:`hddl.parsing.core.parse_source` makes one :class:`_Reader` per file.  A fast
balanced-parenthesis pre-scan over the token list finds the ``(define (KIND NAME)`` head and the
top-level ``(:...)`` forms; each form is parsed on its own (start rules ``define_head``,
``domain_item``, ``problem_item``, ``tasks_item``), so a bad declaration cannot hide the errors
of the next one, and a form left open is closed where the next top-level form starts.  A form
that does not parse is reported and handed to :mod:`hddl.parsing.recovery`.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import field
from itertools import accumulate, compress, repeat
from typing import TYPE_CHECKING, Any, cast

from .. import ast as A
from .. import codes
from ..diagnostics import Diagnostic
from ..source import Source, Span
from . import fast
from .comments import attach_comments
from .driver import Driver, NoParse
from .lexer import Block, BlockLexer, Tok, Tokens
from .limits import EVERY, Budget, budget
from .recovery import name_unnamed, recover_declaration
from .transform import Builder, Section

if TYPE_CHECKING:  # pragma: no cover
    from dataclasses import dataclass

    from lark import Lark
    from lark.exceptions import UnexpectedToken

    from .core import Parser
    from .lark_fallback import LarkDriver
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

#: top-level forms, by file kind (the keyword after the form's "(")
TOP_LEVEL = {
    "domain": (":requirements", ":types", ":constants", ":predicates", ":functions",
               ":task", ":method", ":action"),
    "problem": (":domain", ":requirements", ":objects", ":htn", ":init", ":goal", ":metric",
                ":constraints"),
    "tasks": (":task",),
}
_ALL_TOP = frozenset(k for ks in TOP_LEVEL.values() for k in ks)
_DELTA = {"(": 1, ")": -1}
_ITEM_RULE = {"domain": "domain_item", "problem": "problem_item", "tasks": "tasks_item"}

#: the deepest nesting of parentheses a top-level form may have (the form's own "(" is level 1).
#: Real files stay far below it (the IPC 2020 corpus peaks at 6); a form nested deeper is
#: reported (H049) at the first "(" past the limit and skipped, so every later stage — writer,
#: validator, grounder, verifier — only ever sees formulas it can walk.
MAX_NESTING = 128


# ------------------------------------------------------------------------------ the file reader


@dataclass(slots=True)
class _Reader:
    source: Source
    tokens: Tokens
    parser: Parser
    builder: Builder
    diagnostics: list[Diagnostic] = field(default_factory=list)
    use_fast: bool = True
    #: parse a clean domain/task file with one call of the `file` rule
    use_whole: bool = True
    #: run Lark's table with :class:`hddl.parsing.driver.Driver` (Lark's own driver on errors)
    use_driver: bool = True
    #: offset just after the last top-level form (comments after it are trailing)
    last_form_end: int = 0
    #: index of the token of the last syntax error (``hi`` of its block at the end of a form)
    last_error: int = -1
    #: start indices of the forms nested deeper than MAX_NESTING (reported, not parsed)
    too_deep: set[int] = field(default_factory=set)
    #: the depth of parentheses after each token, and the indices of top-level keywords
    #: that follow a '(' (made by the first scan_form)
    _depth: list[int] | None = None
    _tops: list[int] | None = None
    #: the H003 of each form closed where the next top-level form starts, by its start index
    left_open: dict[int, Diagnostic] = field(default_factory=dict)
    #: declarations that had no name, read under a placeholder, with their H017 (recovery)
    unnamed: list[tuple[Any, Diagnostic]] = field(default_factory=list)

    @property
    def lark(self) -> Lark:
        """Lark's parser (loaded on first use: only forms with errors need it)."""
        return self.parser.lark

    @property
    def driver(self) -> Driver | LarkDriver:
        return self.parser.driver

    @property
    def lexer(self) -> BlockLexer:
        return self.parser.lexer

    def span_of(self, k: int) -> Span:
        """The span of token ``k`` (the end of the text for ``k`` past the last token)."""
        toks = self.tokens
        if k >= len(toks.values):
            n = len(self.source.text)
            return self.source.span(n, n)
        s = toks.starts[k]
        return self.source.span(s, s + len(toks.values[k]))

    def add(self, code: str, message: str, span: Span | None, *, hint: str | None = None,
            context: str | None = None, related: tuple[Any, ...] = ()) -> None:
        self.diagnostics.append(
            codes.make(code, message, span, hint=hint, context=context, related=related)
        )

    # ---------------------------------------------------------------- one form

    def parse_block(self, lo: int, hi: int, start: str, close: int = 0) -> Any:
        """Parse tokens ``lo..hi`` (plus ``close`` synthetic ')') with a start rule; ``None``
        (and a diagnostic) on a syntax error."""
        toks = self.tokens
        close_at = toks.starts[hi - 1] + len(toks.values[hi - 1]) if hi > lo else 0
        block = Block(toks, lo, hi, close, close_at, self._on_typo)
        context = self.form_context(lo)
        self.builder.context = context
        if self.use_driver:
            mark = len(self.diagnostics)
            try:
                return self.driver.parse(block, start)
            except NoParse:
                # Lark's own driver says why (the state and expected tokens of its exception)
                del self.diagnostics[mark:]
                self.builder.context = context
                block = Block(toks, lo, hi, close, close_at, self._on_typo)
        from lark.exceptions import UnexpectedInput, UnexpectedToken

        try:
            return self.lark.parse(block, start=start)  # type: ignore[arg-type]
        except UnexpectedToken as e:
            self.syntax_error(e, block, start, context)
        except UnexpectedInput as e:  # pragma: no cover - the custom lexer never raises these
            self.add("H001", f"syntax error: {e}", self.span_of(lo), context=context)
        return None

    def form_context(self, lo: int) -> str | None:
        v = self.tokens.values
        if lo + 1 < len(v) and v[lo] == "(" and v[lo + 1][:1] == ":":
            kw = v[lo + 1].lower()
            if kw in (":task", ":method", ":action") and lo + 2 < len(v):
                return f"{kw[1:]} {v[lo + 2]}"
            return kw
        return None

    def _on_typo(self, k: int, written: str, read_as: str) -> None:
        self.add(
            "H006",
            f"unknown keyword '{written}', read as '{read_as}'",
            self.span_of(k),
            hint=f"did you mean '{read_as}'?",
            context=self.form_context_at(k),
        )

    def form_context_at(self, k: int) -> str | None:
        """The context of the top-level form holding token ``k``."""
        v = self.tokens.values
        depth = 0
        for i in range(k, -1, -1):
            if v[i] == ")":
                depth += 1
            elif v[i] == "(":
                if depth == 0 and i + 1 < len(v) and v[i + 1].lower() in _ALL_TOP:
                    return self.form_context(i)
                depth = max(0, depth - 1)
        return None

    def syntax_error(self, e: UnexpectedToken, block: Block, start: str, context: str | None) -> None:
        """Report Lark's syntax error ``e`` (see :func:`hddl.parsing.syntax_errors.syntax_error`)."""
        from .syntax_errors import syntax_error

        syntax_error(self, e, block, start, context)

    # ---------------------------------------------------------------- the whole file

    def read(self, kind_hint: str | None) -> A.Domain | A.Problem | A.TaskAnnotations | None:
        values = self.tokens.values
        n = len(values)
        if n == 0:
            self.add("H002", "empty input: no HDDL here", self.source.span(0, 0))
            return None
        # the head: ( define ( KIND NAME )
        head_end = min(n, 6)
        if not (values[0] == "(" and n > 1 and values[1].lower() == "define"):
            self.add(
                "H012",
                f"expected '(define (domain NAME)' or '(define (problem NAME)', found {_word(values[0])}",
                self.span_of(0),
            )
            return None
        head = self.parse_block(0, head_end, "define_head")
        if head is None:
            return None
        assert isinstance(head, Section)
        kind, name = head.value
        if kind_hint is not None and kind != kind_hint:
            self.add(
                "H011",
                f"expected a {_KIND_WORD[kind_hint]}, found a {_KIND_WORD[kind]} ({name})",
                head.span,
            )
            return None
        sections, end_index = self.read_forms(kind, head_end, head)
        node = _assemble(kind, name, head, sections, self)
        if isinstance(node, A.Domain):
            node = name_unnamed(node, self)
        end_offset = (
            self.tokens.starts[end_index] + 1 if end_index < n else len(self.source.text)
        )
        node = _with_span(node, self.source.span(self.tokens.starts[0], end_offset))
        attach_comments(
            node, self.tokens.comments, self.source, head.span.end, self.last_form_end or head.span.end
        )
        return cast("A.Domain | A.Problem | A.TaskAnnotations", node)

    def read_forms(self, kind: str, i: int, head: Section) -> tuple[list[Section], int]:
        """Split the body into top-level forms and parse them; the index of define's ')'.

        A clean domain or task file (the pre-scan found nothing wrong) is parsed in one Lark
        call with the start rule ``file`` (the per-call set-up costs ~20 µs a form); if that
        meets a syntax error, the forms are parsed one by one so that each error is reported
        on its own.  Problems always go form by form, for the fast path.
        """
        before = len(self.diagnostics)
        forms, end_index = self.scan_body(kind, i, head)
        values = self.tokens.values
        clean = len(self.diagnostics) == before and all(c == 0 for _, _, c in forms)
        if clean and self.use_whole and kind != "problem" and forms and end_index < len(values):
            whole = self.parse_whole(end_index, before)
            if whole is not None:
                j = forms[-1][1]
                self.last_form_end = self.tokens.starts[j - 1] + len(values[j - 1])
                return whole, end_index
        rule = _ITEM_RULE[kind]
        sections: list[Section] = []
        for i, j, close in forms:
            section = None if i in self.too_deep else self.parse_form(i, j, rule, close)
            self.last_form_end = self.tokens.starts[j - 1] + len(values[j - 1])
            if section is not None:
                sections.append(section)
        return sections, end_index

    def parse_whole(self, end_index: int, keep: int) -> list[Section] | None:
        """The sections of the whole file by the ``file`` rule, or ``None`` on a syntax error
        (its diagnostics dropped: the per-form pass reports them)."""
        block = Block(self.tokens, 0, end_index + 1, 0, 0, self._on_typo)
        self.builder.context = None
        try:
            if self.use_driver:
                result: Any = self.driver.parse(block, "file")
            else:
                result = self.lark_parse(block, "file")
        except NoParse:
            del self.diagnostics[keep:]
            return None
        _kind, children = result
        out: list[Section] = []
        for item in children[6:-1]:
            if isinstance(item, Section):
                out.append(item)
            else:
                out.append(Section(_DECL_KIND[type(item)], item, item.span))
        return out

    def lark_parse(self, block: Block, start: str) -> Any:
        """``block`` parsed by Lark's own driver; its error as :class:`NoParse`."""
        from lark.exceptions import UnexpectedInput

        try:
            return self.lark.parse(block, start=start)  # type: ignore[arg-type]
        except UnexpectedInput as e:
            raise NoParse(-1, []) from e

    def scan_body(self, kind: str, i: int, head: Section) -> tuple[list[tuple[int, int, int]], int]:
        """The top-level forms of the body as (start, end, missing ')') and the index of
        define's ')'; reports the unbalanced parentheses and stray tokens on the way."""
        values = self.tokens.values
        n = len(values)
        top = frozenset(TOP_LEVEL[kind])
        forms: list[tuple[int, int, int]] = []
        end_index = n
        #: index of a ')' that closed (define ...) with top-level forms after it
        early_close: int | None = None
        eof_reported = False
        limits = budget()
        while i < n:
            v = values[i]
            if v == ")":
                if i + 2 < n and values[i + 1] == "(" and values[i + 2].lower() in top:
                    if forms and forms[-1][1] == i and not forms[-1][2] and self._depth \
                            and self._depth[-1] < 0 and forms[-1][0] not in self.too_deep:
                        # the file has a ')' too many and it shows right after this form: read
                        # it with the form, whose recovery finds where it is one too many
                        # (`(not (p ?x))) (q ?x))`: one H004 there, not a syntax error at
                        # `(q` and "extra ')' closes (define ...)" beside it)
                        forms[-1] = (forms[-1][0], i + 1, 0)
                        i += 1
                        continue
                    # either an extra ')' or forms written after the end: decided at the end
                    if early_close is None:
                        early_close = i
                    i += 1
                    continue
                end_index = i
                if early_close is not None:
                    self.add(
                        "H004",
                        f"extra ')': it closes (define ({kind} {head.value[1]}) before the "
                        f"forms that follow",
                        self.span_of(early_close),
                        hint="remove this ')' or the one that closes the form before",
                    )
                if i + 1 < n:
                    self.add(
                        "H007",
                        f"text after the end of the {_KIND_WORD[kind]}: {_word(values[i + 1])}",
                        self.span_of(i + 1),
                        hint="the ')' before it closes (define ...); remove the rest or an extra ')'",
                    )
                return forms, end_index
            if forms and forms[-1][1] == i and not forms[-1][2] and forms[-1][0] not in self.too_deep \
                    and not (v == "(" and i + 1 < n and values[i + 1][:1] == ":"):
                # what follows a form is no form and ends with a ')' too many: an extra ')'
                # closed the form early; the rest up to its real end is read with it, and
                # recovery leaves the extra ')' out (one H004), instead of one error per word
                # or atom after it (6,279 on a 4 MB problem)
                q = self.stray_end(i)
                if q is not None:
                    forms[-1] = (forms[-1][0], q, 0)
                    i = q
                    continue
            if v != "(":
                self.add(
                    "H001",
                    f"unexpected {_word(v)} between top-level forms; expected '(' or ')'",
                    self.span_of(i),
                )
                i += 1
                continue
            j, close, stop_reason, deep = self.scan_form(i, top)
            if limits is not None:
                limits.work(j - i)
            if deep >= 0:
                self.too_deep.add(i)
                self.add(
                    "H049",
                    f"{self.form_words(i, j)} is nested more than {MAX_NESTING} parentheses "
                    f"deep here; hddl reads forms up to {MAX_NESTING} levels",
                    self.span_of(deep),
                    hint="flatten the formula: (and (and a b) c) is (and a b c)",
                )
            if close:
                opened = self.span_of(i)
                what = self.form_words(i, j)
                if stop_reason == "eof":
                    self.add(
                        "H009",
                        f"unexpected end of file: missing ')' to close {what} opened at line "
                        f"{opened.line}, and (define ({kind} {head.value[1]})",
                        self.span_of(n),
                        hint=f"add {close + 1} ')' at the end",
                    )
                    eof_reported = True
                else:
                    self.add(
                        "H003",
                        f"missing ')' to close {what} opened at line {opened.line}",
                        self.span_of(j),
                        hint=f"add {close} ')' before this form",
                    )
                    self.left_open[i] = self.diagnostics[-1]
            forms.append((i, j, close))
            i = j
        if early_close is not None:
            # no ')' for (define ...) at the end: the early one was its end
            self.add(
                "H007",
                f"text after the end of the {_KIND_WORD[kind]}: the ')' at line "
                f"{self.span_of(early_close).line} closes (define ({kind} {head.value[1]}) and "
                f"{self.form_words(early_close + 1, n)} ...) follows it",
                self.span_of(early_close + 1),
                hint="remove the extra ')' before it (the forms after it are read anyway)",
            )
            return forms, early_close
        if eof_reported:
            return forms, n
        self.add(
            "H009",
            f"unexpected end of file: missing ')' to close (define ({kind} {head.value[1]}) "
            f"opened at line {head.span.line}",
            self.span_of(n),
        )
        return forms, n

    def stray_end(self, i: int) -> int | None:
        """The index after the ')' that closes the form the tokens from ``i`` belong to (they
        follow a form that an extra ')' closed early); None when they end balanced before a
        top-level form or the end of the text (then they are stray words between forms)."""
        values = self.tokens.values
        n = len(values)
        depth = 0
        for k in range(i, n):
            w = values[k]
            if w == "(":
                if depth == 0 and k + 1 < n and values[k + 1][:1] == ":":
                    return None
                depth += 1
            elif w == ")":
                depth -= 1
                if depth < 0:
                    return k + 1
        return None

    def form_words(self, i: int, j: int) -> str:
        v = self.tokens.values
        parts = v[i + 1 : min(j, i + 3)]
        if parts and parts[0].lower() in (":task", ":method", ":action"):
            return f"({' '.join(parts)}"
        return f"({parts[0]}" if parts else "("

    def scan_form(self, i: int, top: frozenset[str]) -> tuple[int, int, str, int]:
        """Find the end of the form opening at ``i``: (index after it, missing ')', reason,
        index of the first '(' deeper than :data:`MAX_NESTING` or -1)."""
        values = self.tokens.values
        n = len(values)
        # the common case at C speed: the running depth of the whole file (made once), the
        # closing ')' found by list.index; the token loop below only where a form is left
        # open, nested too deep or unclosed
        if self._depth is None:
            self._depth, self._tops = _depth_and_tops(values, budget())
        running = self._depth
        tops = self._tops
        assert tops is not None
        d0 = running[i - 1] if i else 0
        try:
            j = running.index(d0, i)
        except ValueError:
            j = -1
        if j > i:
            t = bisect_right(tops, i + 1)
            if (t == len(tops) or tops[t] - 1 >= j) and max(running[i:j]) - d0 <= MAX_NESTING:
                return j + 1, 0, "", -1
        depth = 0
        deep = -1
        j = i
        limits = budget()
        due = n if limits is None else j + EVERY
        while j < n:
            if j >= due:  # a form left open or nested too deep: read token by token
                assert limits is not None
                limits.work(EVERY)
                due = j + EVERY
            w = values[j]
            if w == "(":
                if depth and j + 1 < n and values[j + 1].lower() in _ALL_TOP and values[j + 1][:1] == ":":
                    return j, depth, "next", deep
                depth += 1
                if depth > MAX_NESTING and deep < 0:
                    deep = j
            elif w == ")":
                depth -= 1
                if depth == 0:
                    return j + 1, 0, "", deep
            j += 1
        return n, depth, "eof", deep

    def parse_form(self, i: int, j: int, rule: str, close: int) -> Section | None:
        if self.use_fast and not close and rule == "problem_item":
            got = fast.try_form(self, i, j)
            if got is not None:
                return got
        result = self.parse_block(i, j, rule, close)
        if result is None:
            result = self.recover_parameters(i, j, rule, close)
        if result is None:
            result = recover_declaration(self, i, j, rule, close)
        if result is None:
            return None
        if isinstance(result, Section):
            return result
        # a declaration node (task, method, action)
        return Section(_DECL_KIND[type(result)], result, result.span)


    def recover_parameters(self, i: int, j: int, rule: str, close: int) -> Any:
        """A declaration (``:task``, ``:action``, ``:method``) whose ``:parameters`` list has a
        syntax error is kept: the offending words of the list are left out, one by one, until
        the form parses (the error is reported once, by the first attempt), so the rest of the
        file does not get false "task not declared" findings.  None when the error is
        elsewhere or the list cannot be repaired that way."""
        v = self.tokens.values
        if j - i < 4 or v[i] != "(" or v[i + 1].lower() not in (":task", ":action", ":method"):
            return None
        p = q = -1
        depth = 0
        for k in range(i, j):
            w = v[k]
            if w == "(":
                depth += 1
            elif w == ")":
                depth -= 1
            elif depth == 1 and w.lower() == ":parameters":
                p = k + 1
                break
        if p < 0 or p >= j or v[p] != "(":
            return None
        depth = 0
        for k in range(p, j):
            if v[k] == "(":
                depth += 1
            elif v[k] == ")":
                depth -= 1
                if depth == 0:
                    q = k
                    break
        if q < 0:
            return None
        from lark.exceptions import UnexpectedInput

        starts = self.tokens.starts
        close_at = starts[j - 1] + len(v[j - 1])
        drop: set[int] = set()
        bad = self.last_error
        for _ in range(min(50, q - p)):
            if not (p < bad < q) or v[bad] in ("(", ")") or bad in drop:
                return None
            drop.add(bad)
            keep = [k for k in range(i, j) if k not in drop]
            sub = Tokens([v[k] for k in keep], [starts[k] for k in keep], [])
            mark = len(self.diagnostics)
            try:
                return self.lark.parse(Block(sub, 0, len(keep), close, close_at), start=rule)  # type: ignore[arg-type]
            except UnexpectedInput as e:
                del self.diagnostics[mark:]
                tok = getattr(e, "token", None)
                if not isinstance(tok, Tok):
                    return None
                bad = bisect_left(starts, tok.start_pos, i, j)
                if bad >= j or starts[bad] != tok.start_pos:
                    return None
        return None


def _depth_and_tops(values: list[str], limits: Budget | None) -> tuple[list[int], list[int]]:
    """The running depth of parentheses after each token, and the indices of the top-level
    keywords that follow a "(": one pass at C speed, or, with limits in force, one per slab
    of tokens, each reported (a whole 10 MB file takes a second)."""
    n = len(values)
    step = n if limits is None else EVERY * 16
    depth: list[int] = []
    tops: list[int] = []
    d = 0
    for a in range(0, n, step):
        chunk = values if step >= n else values[a : a + step]
        part = list(accumulate(map(_DELTA.get, chunk, repeat(0)), initial=d))
        del part[0]
        d = part[-1]
        depth += part
        lowered = map(str.lower, chunk)
        tops += [k for k in compress(range(a, a + len(chunk)), map(_ALL_TOP.__contains__, lowered))
                 if k and values[k - 1] == "("]
        if limits is not None:
            limits.work(len(chunk))
    return depth, tops


_DECL_KIND: dict[type, str] = {A.Task: "task", A.Method: "method", A.Action: "action"}
_KIND_WORD = {"domain": "domain", "problem": "problem", "tasks": "task file (define (tasks ...))"}


def _word(v: str) -> str:
    return f"'{v}'"


def _with_span(node: Any, span: Span) -> Any:
    object.__setattr__(node, "span", span)
    return node


def _assemble(kind: str, name: str, head: Section, sections: list[Section], r: _Reader) -> Any:
    by: dict[str, list[Any]] = {}
    spans: dict[str, Span] = {}
    for s in sections:
        if s.kind in ("requirements", "types", "constants", "predicates", "functions", "objects", "init"):
            by.setdefault(s.kind, []).extend(s.value)
        else:
            if s.kind in ("domain", "htn", "goal", "metric", "constraints") and s.kind in spans:
                r.add("H010", f"duplicate (:{s.kind} ...); the first one is used", s.keyword or s.span)
                continue
            by.setdefault(s.kind, []).append(s.value)
        spans.setdefault(s.kind, s.span)
    if kind == "domain":
        return A.Domain(
            name,
            tuple(by.get("requirements", ())),
            tuple(by.get("types", ())),
            tuple(by.get("constants", ())),
            tuple(by.get("predicates", ())),
            tuple(by.get("functions", ())),
            tuple(by.get("task", ())),
            tuple(by.get("method", ())),
            tuple(by.get("action", ())),
        )
    if kind == "problem":
        domain = by.get("domain", [""])[0]
        if "domain" not in by:
            r.add("H001", f"problem {name} has no (:domain NAME)", head.span)
        htn = by.get("htn", [None])[0]
        return A.Problem(
            name,
            domain,
            tuple(by.get("requirements", ())),
            tuple(by.get("objects", ())),
            htn,
            tuple(by.get("init", ())),
            by.get("goal", [None])[0],
            by.get("metric", [None])[0],
            by.get("constraints", [None])[0],
        )
    return A.TaskAnnotations(name, tuple(by.get("task", ())))


