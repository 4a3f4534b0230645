"""Whether the integer driver may run on the installed Lark, and the parser when it may not.

The plain tables (:meth:`hddl.parsing.tables.Tables.from_lark`) are read out of Lark's
internals — ``lark.parser.parser.parser.parse_table``, ``Shift``, ``Rule.origin`` /
``.expansion``, the callbacks — which a new Lark may change.  So the tables are made only for a
Lark version of :data:`DRIVER_LARK`, and only kept when a small domain and problem parsed by the
driver over them give exactly (``repr``, spans included) what Lark's own parser gives.  Otherwise
(:func:`driver_tables` says why) the process parses with :class:`LarkDriver` — Lark's own LALR
parser through its public interactive API, behind the driver's interface — with the same ASTs
and diagnostics, only slower, and one :class:`LarkFallbackWarning`.  Only checked tables are
stored in the cache, whose key holds the Lark version (:func:`hddl.parsing.tables.identity`).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

from .driver import Driver, NoParse
from .lexer import Block, BlockLexer, tokenize
from .tables import Tables

if TYPE_CHECKING:  # pragma: no cover
    from lark import Lark

__all__ = ["DRIVER_LARK", "LarkDriver", "LarkFallbackWarning", "driver_tables", "warn_fallback"]

#: the Lark versions (major, minor) whose internals Tables.from_lark and the driver were checked
#: against (tests/test_lark_guard.py); on any other, Lark's own parser runs (same results, slower)
DRIVER_LARK = ((1, 3),)


class LarkFallbackWarning(RuntimeWarning):
    """The integer driver cannot run on the installed Lark: Lark's own parser is used."""


class LarkDriver:
    """Lark's own LALR parser with the interface of :class:`~hddl.parsing.driver.Driver`:
    :meth:`parse` raises :class:`~hddl.parsing.driver.NoParse` with the index of the token it
    stops at and the terminals accepted there (for :meth:`expected`)."""

    def __init__(self, lark: Lark) -> None:
        self.lark = lark

    def parse(self, block: Block, start: str) -> Any:
        from lark.exceptions import UnexpectedInput

        ip: Any = self.lark.parse_interactive(block, start=start)  # type: ignore[arg-type]
        fed = 0
        last = None
        at_end = False
        try:
            # iter_parse yields each token before feeding it: `fed` counts up to the one that
            # fails; the end borrows the last token's position, as Lark.parse does
            for tok in ip.iter_parse():
                fed += 1
                last = tok
            at_end = True
            return ip.feed_eof(last)
        except UnexpectedInput:
            # as the driver: the index of the token, or `hi` for a synthetic ')' and the end
            at = block.hi if at_end else min(block.lo + max(fed - 1, 0), block.hi)
            accepts = frozenset(t for t in ip.accepts() if t != "$END")
            raise NoParse(at, accepts) from None

    def expected(self, accepts: frozenset[str]) -> set[str]:
        """The terminals accepted where :meth:`parse` stopped (Lark's ``accepts()``)."""
        return set(accepts)


def lark_keywords(lark: Lark) -> dict[str, str]:
    """The grammar's keywords from Lark's public ``terminals`` (what the lexer needs)."""
    from .lark_build import lexer_keywords

    return lexer_keywords(lark.terminals)


#: what the check parses: a domain with types, constants, a task, a method with ordering and
#: the flat atoms of the driver's shortcut; a problem with objects, :htn, :init and a goal
_SAMPLES = (
    """(define (domain check)
  (:requirements :typing :hierarchy :negative-preconditions)
  (:types block - object table)
  (:constants t0 - table)
  (:predicates (on ?x - block ?y - object) (clear ?x - object) (holding ?x - block))
  (:task stack :parameters (?x ?y - block))
  (:method m-stack :parameters (?x ?y - block) :task (stack ?x ?y)
    :precondition (and (clear ?x) (not (holding ?y)))
    :ordered-subtasks (and (t1 (pick ?x)) (t2 (put ?x ?y))))
  (:action pick :parameters (?x - block)
    :precondition (and (clear ?x) (on ?x t0)) :effect (and (holding ?x) (not (clear ?x))))
  (:action put :parameters (?x ?y - block)
    :precondition (holding ?x) :effect (and (on ?x ?y) (not (holding ?x)))))
""",
    """(define (problem p1) (:domain check)
  (:objects a b - block)
  (:htn :parameters () :subtasks (and (task0 (stack a b))) :ordering ())
  (:init (clear a) (clear b) (on a t0) (on b t0))
  (:goal (and (on a b))))
""",
)


def _self_check(tables: Tables, lark: Lark, builder: Any) -> str:
    """"" when the driver over ``tables`` parses the samples exactly as Lark's parser does,
    else what differs."""
    from ..source import Source

    drivers = (Driver(tables, tables.callbacks(builder), BlockLexer(tables.keywords), builder),
               LarkDriver(lark))
    for n, text in enumerate(_SAMPLES):
        tokens = tokenize(text)
        got = []
        for d in drivers:
            diagnostics: list[Any] = []
            builder.begin(Source(text, f"<lark check {n}>"), diagnostics)
            builder.context = None
            value = d.parse(Block(tokens, 0, len(tokens.values)), "file")
            got.append(repr((value, diagnostics)))
        if got[0] != got[1]:
            return f"the driver's result on check sample {n} differs from Lark's parser"
    return ""


def driver_tables(lark: Lark, builder: Any) -> tuple[Tables | None, str]:
    """The checked tables of ``lark`` (its transformer is ``builder``), or ``None`` and why
    the driver cannot run on this Lark."""
    import lark as lark_module

    from .lark_build import lark_version

    version = lark_version()
    if version not in DRIVER_LARK:
        known = ", ".join(f"{a}.{b}" for a, b in DRIVER_LARK)
        return None, (f"Lark {lark_module.__version__} is not a version the driver was checked "
                      f"against (hddl.parsing.lark_fallback.DRIVER_LARK: {known})")
    try:
        tables = Tables.from_lark(lark, builder)
        problem = _self_check(tables, lark, builder)
    except Exception as e:  # whatever a Lark of a new shape breaks: the fallback, not a crash
        problem = (f"reading the LALR tables out of Lark's parser failed "
                   f"({type(e).__name__}: {e}; see hddl.parsing.tables.Tables.from_lark)")
    if problem:
        return None, f"Lark {lark_module.__version__}: {problem}"
    return tables, ""


def warn_fallback(problem: str) -> None:
    """The one warning of a process that parses with Lark's own parser."""
    warnings.warn(
        f"hddl parses with Lark's own LALR parser (the same results, slower): {problem}",
        LarkFallbackWarning,
        stacklevel=4,
    )
