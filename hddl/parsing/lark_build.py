"""The Lark parser: built from ``grammars/hddl.lark`` (or read from Lark's cache) and tuned.

Lark is the parser of record: its LALR analysis makes the tables, and its own driver parses the
forms with errors (its ``UnexpectedToken`` carries the parser state, ``accepts()`` and
``match_examples`` the error messages are made from).  Input that parses runs on the integer
driver of :mod:`hddl.parsing.driver` over plain tables taken from this parser
(:mod:`hddl.parsing.tables`), which needs no Lark at all once they are cached; so this module,
and Lark with it, is imported only when the tables are not cached yet or a form has an error.
"""

from __future__ import annotations

from typing import Any, cast

from lark import Lark
from lark.grammar import Rule
from lark.lexer import Lexer

from .grammar import START_RULES, grammar_text
from .lexer import BlockLexer
from .tables import Seq, append, generic, same

__all__ = ["TUNED_LARK", "TokenLexer", "build_lark", "lark_version", "tune", "tuning_problems"]


class TokenLexer(BlockLexer, Lexer):  # type: ignore[misc]
    """The Lark lexer over a :class:`~hddl.parsing.lexer.Block` (pass the block as the text to
    ``Lark.parse``): :class:`~hddl.parsing.lexer.BlockLexer` with the grammar's keywords."""

    __future_interface__ = 2

    def __init__(self, lexer_conf: Any) -> None:
        BlockLexer.__init__(self, lexer_keywords(lexer_conf.terminals))


def lexer_keywords(terminals: Any) -> dict[str, str]:
    """The keywords of the grammar: the lower-cased text of each string terminal -> its name."""
    keywords: dict[str, str] = {}
    for t in terminals:
        pattern = t.pattern
        if type(pattern).__name__ == "PatternStr":
            keywords[pattern.value.lower()] = t.name
    return keywords


def lark_options() -> dict[str, Any]:
    """The options the parser is built with (part of Lark's cache key)."""
    return {
        "parser": "lalr",
        "lexer": TokenLexer,
        "start": START_RULES,
        "maybe_placeholders": False,
    }


def build_lark(builder: Any, *, tune_it: bool = True, cache: bool = True,
               grammar: str | None = None) -> tuple[Lark, str]:
    """A Lark parser with ``builder`` as its transformer, tuned (:func:`tune`) where that is
    safe, and how it was made: ``"cache"``, ``"built"``, ``"built-unstored"`` or
    ``"built-nocache"`` (see :func:`hddl.parsing.cache.cached_lark`).

    With ``cache`` the built parser is read from (or stored in) the per-user cache of
    :mod:`hddl.parsing.cache`; any trouble with the cache falls back to building.
    """
    text = grammar_text() if grammar is None else grammar
    options = lark_options()

    def build() -> Lark:
        return Lark(text, transformer=builder, **options)

    if cache:
        from .cache import cached_lark

        lark, origin = cached_lark(text, options, builder, build)
    else:
        lark, origin = build(), "built-nocache"
    if tune_it:
        tune(lark)
    return cast(Lark, lark), origin


class _IdentityRule(Rule):  # type: ignore[misc]
    __slots__ = ()
    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__


#: the Lark versions (major, minor) whose internals :func:`tune` was checked against; on any
#: other version the parser runs as Lark builds it (the same results, ~20 % slower to parse)
TUNED_LARK = ((1, 3),)


def lark_version() -> tuple[int, int]:
    import lark as _lark

    major, minor, *_ = [*_lark.__version__.split("."), "0", "0"]
    return int(major), int("".join(ch for ch in minor if ch.isdigit()) or 0)


def tuning_problems(lark: Lark) -> list[str]:
    """What :func:`tune` relies on in Lark's internals and does not find here (empty: all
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


def tune(lark: Lark) -> bool:
    """Two per-reduction costs of Lark's LALR driver, removed without changing what it does;
    only on the Lark versions of :data:`TUNED_LARK` whose internals are as expected (else the
    parser stays as Lark built it).  True when tuned.

    * Nonterminal names are ``lark.Token`` (a ``str`` subclass with a Python ``__eq__``) and the
      driver looks ``rule.origin.name`` up in the parse table on every reduction; they become
      plain ``str``.
    * The helper rules of ``x*``/``x+`` and ``_rules`` are inlined into their parent; Lark builds
      a ``Tree`` for each step (three Python calls); here a slotted :class:`~hddl.parsing.tables.Seq` is appended to in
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
            callbacks[rule] = Seq
        elif kind == "ChildFilterLALR_NoPlaceholders":
            inc = list(f.to_include)
            if inc == [(0, True), (1, False)]:
                callbacks[rule] = append
            elif inc == [(0, True)]:
                callbacks[rule] = same
            else:
                callbacks[rule] = generic(inc)
    return True
