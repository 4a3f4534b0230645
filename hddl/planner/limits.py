"""The limits of one planner run — deadline, memory, node budget — shared by every phase.

The grounder and the searches call :meth:`Limits.step` (or :meth:`Limits.tick` for a search
expansion) inside every loop that can run long; every 256 steps it reads the clock, and the
process's resident memory every 1,024 grounding steps or 256 search expansions — every 16 once
three quarters of the memory budget are used.  The stages that are not handed the ``Limits``
(the parser, the goal-problem builder) get it through :func:`hddl.runtime.under_limits` and
report their work in tokens or items to :meth:`Limits.work`: the clock and the memory every
4,096 units (every 256 near the memory budget).  A limit that is hit raises :class:`Stop` with
the outcome (``timeout``, ``memout``, ``node-limit``), so a phase never outlives the limit by
more than 256 steps of its innermost loop (16 near the memory budget).

The clock is :attr:`Limits.clock`: wall time (``time.monotonic``, the default) or the
process's CPU time (``time.process_time``, all its threads; :data:`CLOCKS` names both), so on
a loaded machine a deadline in CPU seconds gives the verdict an idle machine would.  The
deadline is a value of that clock.

The memory limit is a budget for the run, not a ceiling for the process: ``memory_mb`` is what
the run may add to the resident memory in use when it starts (:attr:`Limits.memory_base`).
What the caller holds — a notebook's data, the parse cache of an evaluation worker, memory an
earlier, larger run left with the allocator — is not charged to it, so a process that plans
one problem after another never reports a false MEMOUT because of an earlier one.  The reading
is the resident size now (``/proc/self/statm``; elsewhere ``psutil`` when installed), never
the peak: a peak stays at an earlier run's high-water mark.  Where only the peak is known
(``getrusage``), its growth since the start is used, which never exceeds the real growth
(a MEMOUT may come late there, never falsely).  The process's memory is one, so runs in
threads of one process share it: there, give each its own process.

>>> lim = Limits(max_nodes=2)
>>> lim.tick(); lim.tick()
>>> try:
...     lim.tick()
... except Stop as stop:
...     stop.outcome
'node-limit'
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable

from ..runtime import Stop

__all__ = ["CLOCKS", "INF", "Limits", "Stop", "clock_named", "resident_mb"]

INF = float("inf")
#: the clock is read every this many steps (a power of two minus one: a mask)
CLOCK_MASK = 0xFF
#: memory is read every this many grounding steps
MEMORY_MASK = 0x3FF
#: ... and every this many steps (expansions or grounding steps) once the run has used
#: :data:`NEAR` of its memory budget, so the last stretch before the budget is short
NEAR_MASK = 0xF
NEAR = 0.75
#: parsing reads the clock and the memory every this many units of work (tokens) ...
WORK_EVERY = 4_096
#: ... and every this many near the memory budget
WORK_NEAR = 256

#: the clocks a deadline can be in: wall time, or the CPU time of this process (all threads,
#: user and system; it does not advance while the process sleeps or waits for a core)
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.monotonic, "cpu": time.process_time}


def clock_named(name: str) -> Callable[[], float]:
    """The clock called ``name`` (``"wall"`` or ``"cpu"``); ValueError naming the choices.

    >>> clock_named("cpu") is time.process_time
    True
    """
    try:
        return CLOCKS[name]
    except KeyError:
        raise ValueError(f"unknown clock {name!r} (one of {', '.join(CLOCKS)})") from None

try:
    _PAGE_MB = os.sysconf("SC_PAGE_SIZE") / (1024.0 * 1024.0)
except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
    _PAGE_MB = 0.0


def _peak_rss_mb() -> float:
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return 0.0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # KiB on Linux, bytes on macOS
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def _psutil_rss_mb() -> float | None:
    try:
        import psutil  # type: ignore[import-untyped]  # optional: only where there is no /proc
    except ImportError:
        return None
    try:
        return float(psutil.Process().memory_info().rss) / (1024.0 * 1024.0)
    except Exception:  # pragma: no cover - psutil's own failures (access denied, ...)
        return None


def resident_mb() -> float:
    """The resident memory of this process now, in MiB: ``/proc/self/statm``; where there is
    no ``/proc``, ``psutil`` if it is installed, else the peak so far from ``getrusage``.

    >>> resident_mb() > 0
    True
    """
    try:
        with open("/proc/self/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE_MB
    except (OSError, ValueError, IndexError):
        pass
    now = _psutil_rss_mb()
    return now if now is not None else _peak_rss_mb()


class Limits:
    """Deadline (a value of ``clock``, ``INF`` for none), memory budget in MiB (what
    the run may add to the resident memory in use when the ``Limits`` is made) and node budget
    (search expansions, table computations included) of one run.

    ``clock`` is the clock the deadline is in (``time.monotonic``, the default, or
    ``time.process_time``: see :data:`CLOCKS`); every phase reads the time through it.

    ``by_work`` is true when there is no deadline: the portfolio then shares expansions
    instead of CPU time, so the run — verdict, plan and node counts — is the same on every
    machine and under any load.

    >>> lim = Limits(memory_mb=10_000)
    >>> lim.memory_used() < 10_000
    True
    >>> lim.check_memory()  # far below the budget: no Stop
    """

    __slots__ = ("_due", "_mask", "_near", "clock", "deadline", "expanded", "generated", "max_nodes",
                 "memory_base", "memory_mb", "steps", "work_done")

    def __init__(
        self, deadline: float = INF, memory_mb: float | None = None, max_nodes: int | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.deadline = deadline
        self.clock = clock
        self.memory_mb = memory_mb
        #: the resident memory (MiB) when the run started: the budget is on top of it
        self.memory_base = resident_mb() if memory_mb is not None else 0.0
        self.max_nodes = max_nodes
        self.expanded = 0
        self.generated = 0
        #: grounding steps (join rows, instantiations, pruning passes)
        self.steps = 0
        # the steps at which step() and tick() look at anything (a mask); finer near the
        # memory budget
        self._mask = CLOCK_MASK
        self._near = False
        #: units of work reported by the parser and the goal-problem builder (:meth:`work`)
        self.work_done = 0
        self._due = WORK_EVERY

    @property
    def by_work(self) -> bool:
        return self.deadline == INF

    def check(self, now: float | None = None) -> None:
        """Raise ``timeout`` if the deadline has passed (``now``: a reading of :attr:`clock`)."""
        if (self.clock() if now is None else now) > self.deadline:
            raise Stop("timeout")

    def memory_used(self) -> float:
        """MiB the resident memory has grown by since the run started."""
        return resident_mb() - self.memory_base

    def check_memory(self) -> None:
        """Raise ``memout`` if the run has used up its memory budget."""
        if self.memory_mb is None:
            return
        used = resident_mb() - self.memory_base
        if used > self.memory_mb:
            raise Stop("memout")
        if used > NEAR * self.memory_mb and not self._near:
            self._near = True
            self._mask = NEAR_MASK

    def stopped(self) -> str | None:
        """The outcome (``timeout``, ``memout``) if the deadline has passed or the memory
        budget is used up, else None: asked at the end of a phase (parsing), so that a limit
        hit by its last few units of work is charged to it."""
        try:
            self.check()
            self.check_memory()
        except Stop as stop:
            return stop.outcome
        return None

    def step(self) -> None:
        """One step of a loop that can be long (grounding): the clock every 256 steps, the
        memory every 1,024 (every 16 near the budget)."""
        self.steps = n = self.steps + 1
        if not n & self._mask:
            if not n & CLOCK_MASK and self.clock() > self.deadline:
                raise Stop("timeout")
            if self.memory_mb is not None and (self._near or not n & MEMORY_MASK):
                self.check_memory()

    def work(self, units: int) -> None:
        """``units`` of work of a stage that is not a grounding pass or a search (about one per
        token parsed, per item built): the clock and the memory every 4,096 units (every 256
        near the memory budget).  Stages call it every few thousand units, and once per form
        or item besides; what they report adds up in :attr:`work_done`.

        >>> lim = Limits(deadline=0.0)  # a deadline that has passed
        >>> lim.work(10)  # not yet due: nothing is read
        >>> try:
        ...     lim.work(5_000)
        ... except Stop as stop:
        ...     stop.outcome, lim.work_done
        ('timeout', 5010)
        """
        self.work_done = n = self.work_done + units
        if n >= self._due:
            if self.clock() > self.deadline:
                raise Stop("timeout")
            if self.memory_mb is not None:
                self.check_memory()
            self._due = n + (WORK_NEAR if self._near else WORK_EVERY)

    def tick(self) -> None:
        """One search expansion: the node budget, and the clock and the memory every 256
        expansions (an expansion costs far more than a grounding step, and a search's memory
        grows with every node, so it is read as often as the clock; every 16 near the
        budget)."""
        self.expanded = n = self.expanded + 1
        if self.max_nodes is not None and n > self.max_nodes:
            raise Stop("node-limit")
        if not n & self._mask:
            if not n & CLOCK_MASK and self.clock() > self.deadline:
                raise Stop("timeout")
            if self.memory_mb is not None:
                self.check_memory()
