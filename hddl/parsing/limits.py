"""The limits of a run while it parses: every loop of the parser reports its work.

:func:`hddl.plan` (and ``hddl plan``, and :func:`hddl.load` / ``parse_*`` with ``limits=``)
parse under :func:`hddl.runtime.under_limits`; the parser then reports what it has read to the
:class:`~hddl.planner.limits.Limits` in force (:meth:`~hddl.planner.limits.Limits.work`, which
reads the clock and the memory every 4,096 tokens), and a limit that is hit raises
:class:`~hddl.runtime.Stop` from inside the loop that was running:

* the tokenizer, every :data:`TEXT_CHUNK` characters (it splits the text at C speed, a chunk
  at a time) and every :data:`EVERY` comments;
* the LALR driver (:mod:`.driver`), every :data:`EVERY` tokens it reads, and once per parse;
* Lark's own driver (forms with syntax errors), every :data:`EVERY` tokens its lexer hands out;
* the fast path of ``:init`` and ``:objects`` (:mod:`.fast`), every :data:`EVERY` tokens;
* the split into top-level forms and the per-form loop, once per form;
* error recovery (:mod:`.recovery`), once per repair tried.

With no limits in force (a plain ``hddl.parse_domain``) each of these is one ``None`` test per
loop, not per token: the hot loops run in slabs of :data:`EVERY` tokens only when a budget is
set.  No ``except`` of the parser swallows a :class:`~hddl.runtime.Stop`.

>>> import hddl
>>> from hddl.planner.limits import Limits, Stop
>>> lim = Limits(deadline=0.0)  # a deadline that has already passed
>>> text = "(define (domain d) (:predicates " + "(p ?x) " * 20_000 + "))"
>>> try:
...     hddl.load(text, limits=lim)
... except Stop as stop:
...     print(stop.outcome, lim.work_done < 20_000)  # of 80,000 tokens
timeout True
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

from ..runtime import Budget, Stop, limits_in_force, under_limits

__all__ = ["EVERY", "TEXT_CHUNK", "Budget", "Stop", "budget", "counted", "under_limits"]

#: tokens a hot loop reads between two reports
EVERY = 1_024
#: characters the tokenizer splits between two reports (a few thousand tokens)
TEXT_CHUNK = 1 << 14

T = TypeVar("T")


def budget() -> Budget | None:
    """The limits in force for this parse (None: parse without any)."""
    return limits_in_force()


def counted(items: Iterable[T], limits: Budget) -> Iterator[T]:
    """``items``, reporting every :data:`EVERY` of them to ``limits`` (Lark's driver pulls
    its tokens through this when a budget is set)."""
    n = 0
    for item in items:
        n += 1
        if n == EVERY:
            limits.work(n)
            n = 0
        yield item
    limits.work(n)
