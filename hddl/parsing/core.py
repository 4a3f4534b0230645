"""Reading a whole HDDL/PDDL file: the process-wide parser and the entry point, parse_source.

Each file is read by :class:`hddl.parsing.reader._Reader` (split into top-level forms, each
parsed on its own, recovered, assembled); the big flat forms of problem files (``:objects``,
``:init``) go through :mod:`hddl.parsing.fast`, which yields the same nodes as the grammar (a
test proves it) several times faster.

The parser of a process (:func:`parser`) is the integer driver of :mod:`hddl.parsing.driver`
over the plain tables of :mod:`hddl.parsing.tables`, read from the per-user cache: a file that
parses is read without importing Lark.  A form with a syntax error is parsed again by Lark's own
driver (:mod:`hddl.parsing.lark_build`, loaded then), whose exception the diagnostic is made
from (:mod:`hddl.parsing.syntax_errors`).
"""

from __future__ import annotations

import gc
import threading
from typing import TYPE_CHECKING, Any

from .. import ast as A
from .. import codes
from ..diagnostics import Diagnostic, Report
from ..runtime import paused_gc
from ..source import Source, printable
from .characters import character_errors, encoding_errors
from .driver import Driver
from .grammar import START_RULES as START_RULES  # where it was defined before
from .grammar import grammar_text
from .lexer import MAX_SPELLING_WARNINGS, BlockLexer, Tokens, panda_spellings, tokenize
from .limits import aged_on_stop
from .reader import MAX_NESTING as MAX_NESTING  # where it was defined before
from .reader import TOP_LEVEL as TOP_LEVEL
from .reader import _Reader
from .tables import Tables
from .transform import Builder

if TYPE_CHECKING:  # pragma: no cover
    from dataclasses import dataclass

    from lark import Lark

    from .lark_fallback import LarkDriver
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Parsed", "Parser", "grammar_text", "lark_parser", "parse_source", "parser"]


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


#: tokens from which a parse moves its objects to the oldest GC generation (see parse_source)
_BIG_INPUT = 50_000


# ------------------------------------------------------------------------------ the parser


_LOCK = threading.RLock()
_PARSER: Parser | None = None

#: how the last Lark parser of :func:`build_parser` was made: "cache", "built",
#: "built-unstored", "built-nocache" (see :func:`hddl.parsing.cache.cached_lark`)
PARSER_ORIGIN = ""


class Parser:
    """A parser: the plain tables run by the integer driver with their builder (everything
    valid input needs), and Lark's parser of the same grammar with the same builder, made on
    first use (a form with an error).

    ``origin`` says where the tables came from: ``"cache"`` (read back), ``"built"`` (taken
    from Lark's parser and stored), ``"built-unstored"`` (the cache could not be written),
    ``"built-nocache"`` (the cache is off), ``"lark"`` (:meth:`from_lark`), ``"lark-only"``
    (no tables: the driver cannot run on the installed Lark, so :attr:`driver` is Lark's own
    parser, see :mod:`hddl.parsing.lark_fallback`).
    """

    __slots__ = ("_grammar", "_lark", "builder", "driver", "lexer", "origin", "tables")

    def __init__(self, tables: Tables | None, builder: Builder, origin: str, *, lark: Lark | None = None,
                 grammar: str | None = None) -> None:
        self.tables = tables
        self.builder = builder
        self.origin = origin
        self.driver: Driver | LarkDriver
        if tables is None:
            from .lark_fallback import LarkDriver, lark_keywords

            assert lark is not None, "a parser without tables runs on Lark's parser"
            self.lexer = BlockLexer(lark_keywords(lark))
            self.driver = LarkDriver(lark)
        else:
            self.lexer = BlockLexer(tables.keywords)
            self.driver = Driver(tables, tables.callbacks(builder), self.lexer, builder)
        self._lark = lark
        self._grammar = grammar

    @classmethod
    def from_lark(cls, lark: Lark, builder: Builder, origin: str = "lark") -> Parser:
        """The parser running the tables of ``lark`` (tuned or not; its transformer is
        ``builder``)."""
        return cls(Tables.from_lark(lark, builder), builder, origin, lark=lark)

    @property
    def lark(self) -> Lark:
        """Lark's parser (tuned, with :attr:`builder` as its transformer), built or read from
        Lark's cache on first use."""
        if self._lark is None:
            with _LOCK:
                if self._lark is None:
                    from .lark_build import build_lark

                    self._lark, _origin = build_lark(self.builder, grammar=self._grammar)
        return self._lark


def _load_parser() -> Parser:
    """The tables from the cache, else from Lark's parser (and stored); see :class:`Parser`."""
    from . import cache
    from .tables import Unstorable, identity

    builder = Builder()
    grammar = grammar_text()
    ident = identity(grammar, dir(Builder)) if cache.cache_dir() is not None else None
    if ident is not None:
        data = cache.read_tables(ident)
        if data is not None:
            try:
                return Parser(Tables.from_data(data), builder, "cache", grammar=grammar)
            except Exception:  # a file of an unknown shape: built again below, and replaced
                pass
    from .lark_build import build_lark
    from .lark_fallback import driver_tables, warn_fallback

    lark, _origin = build_lark(builder, grammar=grammar)
    tables, problem = driver_tables(lark, builder)
    if tables is None:  # a Lark whose internals the tables are not known to be read from
        warn_fallback(problem)
        return Parser(None, builder, "lark-only", lark=lark, grammar=grammar)
    made = Parser(tables, builder, "built", lark=lark, grammar=grammar)
    if ident is None:
        made.origin = "built-nocache"
        return made
    try:
        cache.write_tables(ident, tables.data())
        made.origin = "built"
    except (OSError, Unstorable):  # read-only or full disk; a Lark of a new shape
        made.origin = "built-unstored"
    return made


def parser() -> Parser:
    """The process-wide parser (made on first use: its tables read from the per-user cache, or
    taken from Lark's parser and stored there).

    >>> p = parser()
    >>> p.origin in ("cache", "built", "built-unstored", "built-nocache", "lark-only"), p is parser()
    (True, True)
    """
    global _PARSER
    if _PARSER is None:
        with _LOCK:
            if _PARSER is None:
                _PARSER = _load_parser()
    return _PARSER


def build_parser(tune: bool = True, *, cache: bool = True) -> tuple[Lark, Builder]:
    """A new Lark parser with its transformer, tuned where that is safe (see
    :func:`hddl.parsing.lark_build.build_lark`; ``PARSER_ORIGIN`` says how it was made).
    :meth:`Parser.from_lark` makes a :class:`Parser` of it."""
    global PARSER_ORIGIN
    from .lark_build import build_lark

    builder = Builder()
    lark, PARSER_ORIGIN = build_lark(builder, tune_it=tune, cache=cache)
    return lark, builder


def lark_parser() -> tuple[Lark, Builder]:
    """The Lark parser of the process-wide parser (made on first use) and its transformer."""
    p = parser()
    return p.lark, p.builder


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
    made = parser()
    builder = made.builder
    diagnostics: list[Diagnostic] = encoding_errors(source)
    with paused_gc(), aged_on_stop():
        tokens = tokenize(source.text)
        diagnostics.extend(character_errors(source, tokens))
        with _LOCK:
            builder.begin(source, diagnostics)
            reader = _Reader(source, tokens, made, builder, diagnostics, use_fast, use_whole, use_driver)
            node = reader.read(kind)
        if node is not None:  # (not on text that is no definition at all: a model's prose)
            diagnostics.extend(_spelling_findings(source, tokens))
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


#: names that lived here before the module was split, still importable from it (their modules
#: import Lark, so they are loaded on first use)
_MOVED = {
    "TUNED_LARK": ("lark_build", "TUNED_LARK"),
    "TokenLexer": ("lark_build", "TokenLexer"),
    "_tune": ("lark_build", "tune"),
    "lark_version": ("lark_build", "lark_version"),
    "tuning_problems": ("lark_build", "tuning_problems"),
    "example_label": ("syntax_errors", "example_label"),
}


def __getattr__(name: str) -> Any:
    moved = _MOVED.get(name)
    if moved is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"{__package__}.{moved[0]}"), moved[1])

def _spelling_findings(source: Source, tokens: Tokens) -> list[Diagnostic]:
    """H047 for what pandaPIparser rejects though this grammar reads it (see
    :func:`~hddl.parsing.lexer.panda_spellings`), the first of each word; H001 for a '?' with
    no name after it, which neither reads as a variable."""
    out: list[Diagnostic] = []
    warned = 0
    found = panda_spellings(source.text, tokens)
    for k, word, why in found:
        if k < 0:
            offset = tokens.comments[-1][0]
            span = source.span(offset, offset + len(word))
        else:
            span = source.span(tokens.starts[k], tokens.starts[k] + len(word))
        if word == "?":
            out.append(codes.make("H001", "a variable needs a name after '?'", span,
                                  hint="write ?x, ?from, ...: '?' and a letter, then letters, digits, '-' and '_'"))
            continue
        warned += 1
        if warned <= MAX_SPELLING_WARNINGS:
            out.append(codes.make("H047", f"'{printable(word)}': {why}", span,
                                  hint="hddl reads it; spell it as PANDA does so the planner reads it too"))
    if warned > MAX_SPELLING_WARNINGS:
        out.append(codes.make(
            "H047", f"{warned - MAX_SPELLING_WARNINGS} more word(s) that pandaPIparser rejects after this point",
            out[-1].span))
    return out
