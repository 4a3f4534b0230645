"""Reading a whole HDDL/PDDL file: split, parse each top-level form, recover, attach comments.

A fast balanced-parenthesis pre-scan over the token list splits the file into its
``(define (KIND NAME)`` head and its top-level ``(:...)`` forms; each form is parsed on its own
by the Lark LALR parser (start rules ``define_head``, ``domain_item``, ``problem_item``,
``tasks_item`` of ``grammars/hddl.lark``), so a bad declaration cannot hide the errors of the
next one, and a form left open is closed where the next top-level form starts.  The big flat
forms of problem files (``:objects``, ``:init``) go through :mod:`hddl.parsing.fast`, which
yields the same nodes as the grammar (a test proves it) several times faster.
"""

from __future__ import annotations

import difflib
import gc
import importlib.resources
import re
import threading
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field
from itertools import accumulate, compress, repeat
from pathlib import Path
from typing import Any, cast

from lark import Lark
from lark.exceptions import UnexpectedInput, UnexpectedToken
from lark.grammar import Rule

from .. import ast as A
from .. import codes
from ..diagnostics import Diagnostic, Report
from ..runtime import paused_gc
from ..source import UNSAFE, Source, Span, printable
from . import fast
from .driver import NoParse, driver_for
from .lexer import Block, Tok, TokenLexer, Tokens, tokenize
from .limits import EVERY, Budget, Stop, aged_on_stop, budget, search_in_slabs
from .recovery import recover_declaration
from .transform import Builder, Section

__all__ = ["Parsed", "grammar_text", "lark_parser", "parse_source"]

START_RULES = ["file", "define_head", "domain_item", "problem_item", "tasks_item"]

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
#: tokens from which a parse moves its objects to the oldest GC generation (see parse_source)
_BIG_INPUT = 50_000
_ITEM_RULE = {"domain": "domain_item", "problem": "problem_item", "tasks": "tasks_item"}

#: the deepest nesting of parentheses a top-level form may have (the form's own "(" is level 1).
#: Real files stay far below it (the IPC 2020 corpus peaks at 6); a form nested deeper is
#: reported (H049) at the first "(" past the limit and skipped, so every later stage — writer,
#: validator, grounder, verifier — only ever sees formulas it can walk.
MAX_NESTING = 128


@dataclass(slots=True)
class Parsed:
    """What :func:`hddl.load` returns: the (recovered) node, every diagnostic, the source.

    ``node`` is ``None`` only when nothing could be built (empty text, no ``(define``).
    """

    node: A.Domain | A.Problem | A.TaskAnnotations | A.Plan | None
    report: Report
    source: Source

    @property
    def ok(self) -> bool:
        return self.report.ok


# ------------------------------------------------------------------------------ the parser


def grammar_text() -> str:
    """The grammar: ``hddl/grammars/hddl.lark`` in an installed wheel, else the repository's
    ``grammars/hddl.lark`` (editable install, source checkout)."""
    try:
        res = importlib.resources.files("hddl").joinpath("grammars/hddl.lark")
        if res.is_file():
            return res.read_text(encoding="utf-8")
    except (FileNotFoundError, ModuleNotFoundError):  # pragma: no cover - odd installs
        pass
    repo = Path(__file__).resolve().parents[2] / "grammars" / "hddl.lark"
    return repo.read_text(encoding="utf-8")


_LOCK = threading.RLock()
_PARSER: tuple[Lark, Builder] | None = None


#: how the process-wide parser was made: "cache", "built", "built-unstored", "built-nocache"
PARSER_ORIGIN = ""


def build_parser(tune: bool = True, *, cache: bool = True) -> tuple[Lark, Builder]:
    """A new Lark parser with its transformer, tuned (:func:`_tune`) where that is safe.

    With ``cache`` the built parser is read from (or stored in) the per-user cache of
    :mod:`hddl.parsing.cache`; any trouble with the cache falls back to building.
    """
    global PARSER_ORIGIN
    builder = Builder()
    grammar = grammar_text()
    options: dict[str, Any] = {
        "parser": "lalr",
        "lexer": TokenLexer,
        "start": START_RULES,
        "maybe_placeholders": False,
    }

    def build() -> Lark:
        return Lark(grammar, transformer=builder, **options)

    if cache:
        from .cache import cached_lark

        lark, PARSER_ORIGIN = cached_lark(grammar, options, builder, build)
    else:
        lark = build()
    if tune:
        _tune(lark)
    return lark, builder


def lark_parser() -> tuple[Lark, Builder]:
    """The process-wide Lark parser (built on first use) and its transformer."""
    global _PARSER
    if _PARSER is None:
        with _LOCK:
            if _PARSER is None:
                _PARSER = build_parser()
    return _PARSER


class _Seq:
    """What an inlined list rule (``x*``, ``_names``) gives its parent: just ``children``."""

    __slots__ = ("children",)

    def __init__(self, children: list[Any]) -> None:
        self.children = children


class _IdentityRule(Rule):  # type: ignore[misc]
    __slots__ = ()
    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__


def _append(c: list[Any]) -> Any:
    seq = c[0]
    seq.children.append(c[1])
    return seq


def _same(c: list[Any]) -> Any:
    return c[0]


#: the Lark versions (major, minor) whose internals :func:`_tune` was checked against; on any
#: other version the parser runs as Lark builds it (the same results, ~20 % slower to parse)
TUNED_LARK = ((1, 3),)


def lark_version() -> tuple[int, int]:
    import lark as _lark

    major, minor, *_ = [*_lark.__version__.split("."), "0", "0"]
    return int(major), int("".join(ch for ch in minor if ch.isdigit()) or 0)


def tuning_problems(lark: Lark) -> list[str]:
    """What :func:`_tune` relies on in Lark's internals and does not find here (empty: all
    there).  A test prints this list, so a new Lark says exactly what changed."""
    problems: list[str] = []
    try:
        parser = lark.parser.parser.parser
    except AttributeError:
        return ["Lark.parser.parser.parser (the LALR driver) is gone"]
    table = getattr(getattr(parser, "parse_table", None), "states", None)
    if not isinstance(table, dict):
        problems.append("the driver's parse_table.states is not a dict")
    callbacks = getattr(parser, "callbacks", None)
    if not isinstance(callbacks, dict):
        problems.append("the driver's callbacks are not a dict keyed by Rule")
        return problems
    if not all(isinstance(r, Rule) for r in callbacks):
        problems.append("callback keys are not lark.grammar.Rule")
    if isinstance(table, dict) and not any(
        isinstance(arg, Rule) for acts in table.values() for _, (_a, arg) in acts.items()
    ):
        problems.append("the parse table's reduce actions do not hold lark.grammar.Rule objects")
    for rule, f in callbacks.items():
        name = getattr(getattr(rule, "origin", None), "name", None)
        if not isinstance(name, str):
            problems.append("Rule.origin.name is not a str subclass")
            break
        if not name.startswith("_"):
            continue
        kind = type(f).__name__
        if kind == "ChildFilterLALR_NoPlaceholders":
            inc = getattr(f, "to_include", None)
            if not isinstance(inc, list) or not all(
                isinstance(x, tuple) and len(x) == 2 for x in inc
            ):
                problems.append("ChildFilterLALR_NoPlaceholders.to_include is not a list of (index, expand)")
                break
        elif kind != "partial":
            problems.append(f"an inlined rule's callback is a {kind}, not partial or ChildFilterLALR_NoPlaceholders")
            break
    return problems


def _tune(lark: Lark) -> bool:
    """Two per-reduction costs of Lark's LALR driver, removed without changing what it does;
    only on the Lark versions of :data:`TUNED_LARK` whose internals are as expected (else the
    parser stays as Lark built it).  True when tuned.

    * Nonterminal names are ``lark.Token`` (a ``str`` subclass with a Python ``__eq__``) and the
      driver looks ``rule.origin.name`` up in the parse table on every reduction; they become
      plain ``str``.
    * The helper rules of ``x*``/``x+`` and ``_rules`` are inlined into their parent; Lark builds
      a ``Tree`` for each step (three Python calls); here a slotted ``_Seq`` is appended to in
      place, as Lark's own left-recursion optimisation does with the tree's list.
    """
    if lark_version() not in TUNED_LARK or tuning_problems(lark):
        return False
    parser = lark.parser.parser.parser
    for acts in parser.parse_table.states.values():
        for _, (_action, arg) in acts.items():
            origin = getattr(arg, "origin", None)
            if origin is not None and type(origin.name) is not str:
                origin.name = str(origin.name)
    # rules compare by identity (the table and the callbacks hold the same objects): the
    # driver's `assert arg != end_state` and `callbacks[rule]` then run in C, not through
    # `Rule.__eq__`/`__hash__` in Python, on every reduction
    for acts in parser.parse_table.states.values():
        for _, (_action, arg) in acts.items():
            if type(arg) is Rule:
                arg.__class__ = _IdentityRule
    for rule in parser.callbacks:
        rule.__class__ = _IdentityRule
    parser.callbacks = callbacks = dict(parser.callbacks.items())
    for rule, f in list(callbacks.items()):
        if type(rule.origin.name) is not str:
            rule.origin.name = str(rule.origin.name)
        if not rule.origin.name.startswith("_"):
            continue
        kind = type(f).__name__
        if kind == "partial":
            callbacks[rule] = _Seq
        elif kind == "ChildFilterLALR_NoPlaceholders":
            inc = list(f.to_include)
            if inc == [(0, True), (1, False)]:
                callbacks[rule] = _append
            elif inc == [(0, True)]:
                callbacks[rule] = _same
            else:
                callbacks[rule] = _generic(inc)
    return True


def _generic(inc: list[tuple[int, bool]]) -> Any:
    def cb(c: list[Any]) -> _Seq:
        out: list[Any] = []
        for i, expand in inc:
            if expand:
                out.extend(c[i].children)
            else:
                out.append(c[i])
        return _Seq(out)

    return cb


# ------------------------------------------------------------------------------ words for errors

_TERMINAL_WORDS = {
    "LPAR": "'('",
    "RPAR": "')'",
    "NAME": "a name",
    "VAR": "a variable (?x)",
    "NUMBER": "a number",
    "KEYWORD": "a requirement flag (:typing)",
    "$END": "the end of the text",
}


def _terminal_word(name: str, lark: Lark) -> str:
    w = _TERMINAL_WORDS.get(name)
    if w is not None:
        return w
    for t in lark.terminals:
        if t.name == name:
            return f"'{t.pattern.value}'"
    return name.lower()


def _token_word(tok: Any) -> str:
    t = tok.type
    if t == "$END":
        return "the end of the form"
    v = tok.value
    if t in ("LPAR", "RPAR"):
        return f"'{v}'"
    if t == "VAR":
        return f"variable '{v}'"
    if t == "NAME":
        return f"name '{v}'"
    if t == "NUMBER":
        return f"number '{v}'"
    return f"'{v}'"


#: what a NAME is, by the nearest keyword before it
_NAME_ROLE = {
    ":predicates": "a predicate name",
    ":precondition": "a predicate name",
    ":effect": "a predicate name",
    ":goal": "a predicate name",
    ":init": "a predicate name",
    "and": "a predicate name",
    "or": "a predicate name",
    "not": "a predicate name",
    ":task": "a task name",
    ":action": "an action name",
    ":method": "a method name",
    ":subtasks": "a task name or a subtask id",
    ":tasks": "a task name or a subtask id",
    ":ordered-subtasks": "a task name",
    ":ordered-tasks": "a task name",
    ":ordering": "a subtask id",
    ":types": "a type name",
    ":objects": "an object name",
    ":constants": "a constant name",
    ":domain": "the domain's name",
    "-": "a type name",
    "<": "a subtask id",
    ">": "a subtask id",
    "define": "'domain', 'problem' or 'tasks'",
}


# ------------------------------------------------------------------------------ the file reader


@dataclass(slots=True)
class _Reader:
    source: Source
    tokens: Tokens
    lark: Lark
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
                return driver_for(self.lark).parse(block, start)
            except NoParse:
                # Lark's own driver says why (the state and expected tokens of its exception)
                del self.diagnostics[mark:]
                self.builder.context = context
                block = Block(toks, lo, hi, close, close_at, self._on_typo)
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
        tok = e.token
        if isinstance(tok, Tok):
            k = bisect_left(self.tokens.starts, tok.start_pos, block.lo, block.hi)
            if k < block.hi and self.tokens.starts[k] != tok.start_pos:
                k = block.hi
        else:
            k = block.hi
        self.last_error = k
        if tok.type == "$END" or k >= block.hi:
            # the synthetic ')' or the end of the form: point just after the last token
            k = block.hi
            span = self.span_of(block.hi - 1) if block.hi > block.lo else self.span_of(block.lo)
            if block.hi > block.lo:
                end = span.end
                span = self.source.span(end, end)
        else:
            span = self.span_of(k)
        expected = sorted(_accepts(e))
        words = self.expected_words(expected, k, block)
        got = _token_word(tok)
        hint: str | None = None
        code = "H001"
        if tok.type == "KEYWORD" or (isinstance(tok, Tok) and tok.value[:1] == ":" and tok.type not in expected):
            code = "H005"
            options = [
                self.lark_terminal_value(x) for x in expected if self.lark_terminal_value(x)[:1] == ":"
            ]
            if start in _ITEM_RULE.values() and k == block.lo + 1:
                code = "H008"
                kind = next(kk for kk, rr in _ITEM_RULE.items() if rr == start)
                options = list(TOP_LEVEL[kind])
                allowed = ", ".join(options)
                msg = (
                    f"'{tok.value}' is not a top-level form of a {kind} file; "
                    f"expected one of {allowed}"
                )
            else:
                msg = f"unexpected {got}; expected {words}"
            written = tok.value.lower()
            close = [o for o in options if len(written) > 2 and o.startswith(written)][:1] or \
                difflib.get_close_matches(written, options, n=1, cutoff=0.6)
            if close:
                hint = f"did you mean '{close[0]}'?"
            self.add(code, msg, span, hint=hint, context=context)
            return
        if tok.type == "$END":
            msg = f"unexpected end of the form; expected {words}"
        else:
            msg = f"unexpected {got}; expected {words}"
        prev = self.tokens.values[k - 1] if block.lo < k <= block.hi else ""
        lexer = self.lark.parser.lexer
        if prev and lexer.base_type(prev) in lexer.word_keywords and k - 2 >= block.lo \
                and self.tokens.values[k - 2] == "(":
            hint = f"'{prev}' cannot appear here, so it was read as a name"
        if hint is None:
            hint = example_label(e, start)
        self.add(code, msg, span, hint=hint, context=context)

    def lark_terminal_value(self, name: str) -> str:
        for t in self.lark.terminals:
            if t.name == name:
                return str(t.pattern.value)
        return ""

    def expected_words(self, expected: list[str], k: int, block: Block) -> str:
        words: list[str] = []
        for name in expected:
            if name == "NAME":
                words.append(self.name_role(k, block))
            else:
                words.append(_terminal_word(name, self.lark))
        # keywords first in a stable order, then the rest
        words = sorted(dict.fromkeys(words), key=lambda w: (w.startswith("a") or w.startswith("the"), w))
        if len(words) > 6:
            words = [*words[:6], "..."]
        if len(words) == 1:
            return words[0]
        return ", ".join(words[:-1]) + " or " + words[-1]

    def name_role(self, k: int, block: Block) -> str:
        v = self.tokens.values
        for i in range(min(k, len(v)) - 1, block.lo - 1, -1):
            role = _NAME_ROLE.get(v[i].lower())
            if role is not None:
                return role
        return "a name"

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
                result: Any = driver_for(self.lark).parse(block, "file")
            else:
                result = self.lark.parse(block, start="file")  # type: ignore[arg-type]
        except (UnexpectedInput, NoParse):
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


#: typical mistakes, by the start rule of the form they occur in: Lark's ``match_examples``
#: finds the one whose parser state (and accepted tokens) match an error; its label is the hint
_EXAMPLES: dict[str, dict[str, list[str]]] = {
    "domain_item": {
        "a predicate is declared as (name ?x - type ...)": ["(:predicates (?x))", "(:predicates (p) ?x)"],
        "the parameters are a list in parentheses: :parameters (?x - type ...)": [
            "(:action a :parameters ?x)", "(:task t :parameters ?x)", "(:method m :parameters ?x)",
        ],
        "a method gives its task as :task (task-name ?args ...) after :parameters": [
            "(:method m :parameters (?x) :subtasks ())", "(:method m :parameters (?x) :precondition ())",
        ],
        "a subtask is (id (task ?args ...)) or (task ?args ...)": [
            "(:method m :parameters () :task (t) :subtasks (and ((t1))))",
            "(:method m :parameters () :task (t) :subtasks (and (t1 (t2 ?x) ?y)))",
        ],
        "an ordering is (< id1 id2), several in (and ...)": [
            "(:method m :parameters () :task (t) :subtasks () :ordering (and (t1 t2)))",
            "(:method m :parameters () :task (t) :subtasks () :ordering (t1 t2))",
        ],
        "a typed list is ?x ?y - type: a '-' must be followed by one type": [
            "(:action a :parameters (?x - ))", "(:action a :parameters (?x - - t))", "(:types a - )",
        ],
        "an atom is (predicate ?args ...): a predicate name comes first": [
            "(:action a :precondition (?x))", "(:action a :effect (?x))", "(:action a :precondition (and (?x)))",
        ],
        "the parts of an action are :parameters, :precondition and :effect": [
            "(:action a foo)", "(:action a :parameters () foo)",
        ],
    },
    "problem_item": {
        "an initial fact is (predicate object ...) with no variables": ["(:init (?x))", "(:init ((p)))"],
        "objects are listed as o1 o2 - type": ["(:objects ?x)", "(:objects a - )"],
        "the initial task network lists subtasks: (:htn :subtasks (and (task0 (t o1)) ...))": [
            "(:htn (t))", "(:htn :parameters () (t))",
        ],
    },
}
_EXAMPLE_CACHE: dict[tuple[str, int, int, str], str | None] = {}


def example_label(e: UnexpectedToken, start: str) -> str | None:
    """The label of the example mistake that matches error ``e`` (``None`` if none does)."""
    examples = _EXAMPLES.get(start)
    state = getattr(e, "state", None)
    if not examples or state is None:
        return None
    key = (start, len(state.state_stack), state.position, str(e.token.type))
    if key in _EXAMPLE_CACHE:
        return _EXAMPLE_CACHE[key]
    lark, _builder = lark_parser()

    def parse_example(text: str) -> Any:
        src = Source(text, "<example>")
        toks = tokenize(text)
        block = Block(toks, 0, len(toks.values))
        saved = (_builder.span, _builder.diagnostics)
        _builder.begin(src, [])
        try:
            return lark.parse(block, start=start)  # type: ignore[arg-type]
        finally:
            _builder.span, _builder.diagnostics = saved

    try:
        label = e.match_examples(parse_example, examples, token_type_match_fallback=True)
    except Stop:
        raise  # a limit of the run
    except Exception:  # pragma: no cover - a broken example must not hide the real error
        label = None
    _EXAMPLE_CACHE[key] = label
    return label


def _accepts(e: UnexpectedToken) -> set[str]:
    """The terminals the parser accepts at the error: Lark's ``accepts()`` (it simulates the
    reductions, so it is exact where LALR merged states make ``expected`` too wide)."""
    ip = getattr(e, "interactive_parser", None)
    if ip is not None:
        try:
            got = {t for t in ip.accepts() if t != "$END"}
            if got:
                return got
        except Stop:
            raise  # a limit of the run
        except Exception:  # pragma: no cover - fall back to the table's view
            pass
    return set(e.expected)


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


# ------------------------------------------------------------------------------ comments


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


# ------------------------------------------------------------------------------ entry point


def parse_source(
    source: Source,
    kind: str | None = None,
    *,
    use_fast: bool = True,
    use_whole: bool = True,
    use_driver: bool = True,
) -> Parsed:
    """Parse a whole source; never raises on bad input.

    ``use_fast=False`` reads :objects/:init with the grammar too, ``use_whole=False`` parses a
    clean domain form by form, ``use_driver=False`` runs Lark's own LALR driver throughout (all
    three only to test that the shortcuts change nothing).
    """
    lark, builder = lark_parser()
    diagnostics: list[Diagnostic] = _encoding_errors(source)
    with paused_gc(), aged_on_stop():
        tokens = tokenize(source.text)
        diagnostics.extend(_character_errors(source, tokens))
        with _LOCK:
            builder.begin(source, diagnostics)
            reader = _Reader(source, tokens, lark, builder, diagnostics, use_fast, use_whole, use_driver)
            node = reader.read(kind)
        if len(tokens.values) >= _BIG_INPUT and gc.isenabled() is False:
            # The AST of a big file is millions of young objects with no cycles: once the
            # collector is back on, its first young-generation pass (and the next ones, as
            # they age) would scan them all — 0.3 s on a 4 MB problem.  freeze() + unfreeze()
            # moves every tracked object straight to the oldest generation in O(1) (and
            # resets the young count), so they are only scanned by full collections.
            gc.freeze()
            gc.unfreeze()
    report = Report(diagnostics, {source.path or "<string>": source})
    return Parsed(node, report, source)



#: undecodable byte sequences reported one by one before the rest are summed up
_MAX_ENCODING_ERRORS = 10


def _encoding_errors(source: Source) -> list[Diagnostic]:
    """H040 for each byte sequence of the file that is not valid UTF-8 (or UTF-16): a Latin-1
    file must not pass with its names silently changed."""
    out: list[Diagnostic] = []
    bad = source.invalid
    for offset, raw in bad[:_MAX_ENCODING_ERRORS]:
        span = source.span(offset, offset + 1)
        shown = " ".join(f"0x{b:02X}" for b in raw[:8]) + (" ..." if len(raw) > 8 else "")
        what = (f"the byte {shown} is" if len(raw) == 1 else f"the bytes {shown} are") if raw else "a character is"
        out.append(
            codes.make(
                "H040",
                f"{what} not valid UTF-8 (line {span.line}, column {span.column}; read as U+FFFD)",
                span,
                hint="save the file as UTF-8 (files are read as UTF-8, with or without a BOM, or UTF-16 with a BOM)",
            )
        )
    if len(bad) > _MAX_ENCODING_ERRORS:
        offset = bad[_MAX_ENCODING_ERRORS][0]
        out.append(
            codes.make(
                "H040",
                f"{len(bad) - _MAX_ENCODING_ERRORS} more invalid byte sequence(s) after this point",
                source.span(offset, offset + 1),
            )
        )
    return out


_NAME_UNSAFE = re.compile(UNSAFE.pattern[:-1] + "/]")


def _character_errors(source: Source, tokens: Tokens) -> list[Diagnostic]:
    """H041 for a word holding a control, escape or bidi character, or a '/' (other than the
    division operator): it cannot be a name, printed safely or passed to a planner.  The text is
    searched once; words are looked up only where such a character is."""
    text = source.text
    if not search_in_slabs(_NAME_UNSAFE, text):
        return []
    starts, values = tokens.starts, tokens.values
    out: list[Diagnostic] = []
    flagged: set[int] = set()
    limits = budget()
    for c, m in enumerate(_NAME_UNSAFE.finditer(text), 1):
        if limits is not None and not c % EVERY:
            limits.work(EVERY)
        k = bisect_left(starts, m.start() + 1) - 1
        if k < 0 or k in flagged or not (starts[k] <= m.start() < starts[k] + len(values[k])):
            continue  # in a comment or between words (snippets show it escaped)
        word = values[k]
        if word == "/":
            continue
        flagged.add(k)
        bad = m.group()
        what = "'/'" if bad == "/" else f"the character {printable(bad)}"
        out.append(
            codes.make(
                "H041",
                f"'{word}' cannot be a name: it holds {what}",
                source.span(starts[k], starts[k] + len(word)),
                hint="a name may not hold control, escape or bidirectional-text characters, nor '/'",
            )
        )
        if len(out) >= 100:
            break
    return out
