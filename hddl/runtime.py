"""Process-level helpers shared by the stages: the collector paused, the limits of a run.

The limits of a planner run (:class:`hddl.planner.limits.Limits`) reach the stages that are not
handed them explicitly — the parser, the goal-problem builder — through :func:`under_limits`
(a context variable, so threads and asyncio tasks each see their own): such a stage asks
:func:`limits_in_force` and reports its work on what it gets; a limit that is hit raises
:class:`Stop`, which every stage lets through.

>>> class Count:
...     def __init__(self): self.units = 0
...     def work(self, units): self.units += units
>>> c = Count()
>>> with under_limits(c):
...     limits_in_force() is c
True
>>> limits_in_force() is None
True
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Protocol

__all__ = ["Budget", "Stop", "limits_in_force", "paused_gc", "under_limits"]


class Stop(Exception):
    """A limit was hit; ``outcome`` says which (``timeout``, ``memout``, ``node-limit``).

    Raised by :class:`hddl.planner.limits.Limits` inside whatever stage is running; no stage
    catches it except the planner, which turns it into the result's status (``except
    Exception`` blocks in the stages re-raise it first).
    """

    def __init__(self, outcome: str) -> None:
        super().__init__(outcome)
        self.outcome = outcome


class Budget(Protocol):
    """What a stage without a ``Limits`` of its own reports its work to."""

    def work(self, units: int) -> None:
        """``units`` of work done (about one per token or item); may raise :class:`Stop`."""


_IN_FORCE: ContextVar[Budget | None] = ContextVar("hddl_limits_in_force", default=None)


def limits_in_force() -> Budget | None:
    """The limits set by the innermost :func:`under_limits` of this context, or None."""
    return _IN_FORCE.get()


@contextmanager
def under_limits(limits: Budget | None) -> Iterator[None]:
    """Run the block with ``limits`` in force (``None``: none, even inside an outer block)."""
    token = _IN_FORCE.set(limits)
    try:
        yield
    finally:
        _IN_FORCE.reset(token)


@contextmanager
def paused_gc() -> Iterator[None]:
    """Pause Python's cyclic garbage collector inside the block (restored afterwards).

    Parsing, grounding and search allocate millions of small objects that form no cycles;
    the collector would rescan them again and again (20-40 % of the time on big inputs, and
    pauses of a second that delay reading the clock).  Reference counting still frees them.

    >>> import gc
    >>> with paused_gc():
    ...     gc.isenabled()
    False
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
