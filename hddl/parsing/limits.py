"""The limits of a run while it parses: every loop of the parser reports its work.

:func:`hddl.plan` (and ``hddl plan``, and :func:`hddl.load` / ``parse_*`` with ``limits=``)
parse under :func:`hddl.runtime.under_limits`; the parser then reports what it has read to the
:class:`~hddl.planner.limits.Limits` in force (:meth:`~hddl.planner.limits.Limits.work`, which
reads the clock and the memory every 4,096 tokens), and a limit that is hit raises
:class:`~hddl.runtime.Stop` from inside the loop that was running:

* the tokenizer, every :data:`TEXT_CHUNK` characters (it splits the text at C speed, a chunk
  at a time) and every :data:`EVERY` comments;
* the LALR driver (:mod:`.driver`), every :data:`EVERY` tokens it reads, and once per parse;
* Lark's own driver (forms with syntax errors), its lexer making and handing out the tokens
  :data:`EVERY` × 4 at a time;
* the fast path of ``:init`` and ``:objects`` (:mod:`.fast`), every :data:`EVERY` tokens;
* the split into top-level forms, once per form, and its running depth of parentheses,
  every :data:`EVERY` × 16 tokens;
* the search for characters that cannot be in a name, every :data:`SCAN_CHUNK` characters;
* error recovery (:mod:`.recovery`), once per repair tried;
* attaching the comments to the declarations, every :data:`EVERY` comments.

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

import gc
import re
from collections.abc import Iterator
from contextlib import contextmanager

from ..runtime import Budget, Stop, limits_in_force, under_limits

__all__ = [
    "EVERY",
    "SCAN_CHUNK",
    "TEXT_CHUNK",
    "Budget",
    "Stop",
    "aged_on_stop",
    "budget",
    "search_in_slabs",
    "under_limits",
]

#: tokens a hot loop reads between two reports
EVERY = 1_024
#: characters the tokenizer splits between two reports (a few thousand tokens)
TEXT_CHUNK = 1 << 14

#: characters a whole-text scan at C speed (a regular expression) reads between two reports
SCAN_CHUNK = 1 << 18

def budget() -> Budget | None:
    """The limits in force for this parse (None: parse without any)."""
    return limits_in_force()


def search_in_slabs(pattern: re.Pattern[str], text: str) -> bool:
    """Whether ``pattern`` (one character or a few: no match may span :data:`SCAN_CHUNK`
    characters) occurs in ``text``: one search, or, with limits in force, one per slab of
    :data:`SCAN_CHUNK` characters, each reported as :data:`EVERY` units."""
    limits = budget()
    if limits is None or len(text) <= SCAN_CHUNK:
        return pattern.search(text) is not None
    for a in range(0, len(text), SCAN_CHUNK):
        if pattern.search(text, a, a + SCAN_CHUNK) is not None:
            return True
        limits.work(EVERY)
    return False


@contextmanager
def aged_on_stop() -> Iterator[None]:
    """Inside a block that pauses the collector: when a :class:`~hddl.runtime.Stop` leaves it,
    what the parser built so far (alive in the traceback's frames until the caller lets go)
    is moved to the oldest generation, as :func:`~hddl.parsing.core.parse_source` does with a
    big AST — else the collector's first young pass, once it is back on, scans millions of
    objects (a quarter of a second after a 10 MB file) before the result is out."""
    try:
        yield
    except Stop:
        if not gc.isenabled():
            gc.freeze()
            gc.unfreeze()
        raise
