"""What a planner returns: a status enum, the plan with its decomposition, and statistics.

Shared by the embedded planner and the external backends, so callers never care which ran.
"""

from __future__ import annotations

import enum
from dataclasses import field
from typing import TYPE_CHECKING, Any

from ..ast import Plan

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Insertion", "PlanResult", "PlanStats", "PlanStatus"]


class PlanStatus(str, enum.Enum):
    SOLVED = "solved"
    #: proven: the search space was exhausted
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    MEMOUT = "memout"
    #: the node budget (``max_nodes``) ran out: nothing proven, and the same on every machine
    NODE_LIMIT = "node-limit"
    #: the input could not be planned on (invalid domain/problem, tool failure); see ``message``
    ERROR = "error"


@dataclass(slots=True)
class PlanStats:
    """Sizes and timings of one planner run (seconds)."""

    facts: int = 0
    ground_actions: int = 0
    ground_tasks: int = 0
    ground_methods: int = 0
    nodes_expanded: int = 0
    nodes_generated: int = 0
    time_ground: float = 0.0
    time_search: float = 0.0
    time_total: float = 0.0
    search: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "facts": self.facts,
            "ground_actions": self.ground_actions,
            "ground_tasks": self.ground_tasks,
            "ground_methods": self.ground_methods,
            "nodes_expanded": self.nodes_expanded,
            "nodes_generated": self.nodes_generated,
            "time_ground": self.time_ground,
            "time_search": self.time_search,
            "time_total": self.time_total,
            "search": self.search,
            **({"extra": self.extra} if self.extra else {}),
        }


@dataclass(frozen=True, slots=True)
class Insertion:
    """An action inserted by task-insertion planning (``plan(..., insertion=True)``): not
    produced by any decomposition.

    ``position`` is its index in ``plan.steps`` (equal to its step id); ``after`` is the number
    of steps the hierarchy produced that run before it (``after == 3``: inserted after the
    hierarchy's third action).
    """

    position: int
    name: str
    args: tuple[str, ...]
    after: int

    @property
    def action(self) -> str:
        """The ground action as written in HDDL: ``(name arg ...)``."""
        return "(" + " ".join((self.name, *self.args)) + ")"


@dataclass(slots=True)
class PlanResult:
    """The outcome of planning.

    ``plan`` is set exactly when ``status`` is SOLVED; it holds the primitive steps and the
    decomposition (method applications) as in the IPC 2020 plan format.
    """

    status: PlanStatus
    plan: Plan | None = None
    message: str = ""
    stats: PlanStats = field(default_factory=PlanStats)
    #: which planner produced it ("embedded", "panda")
    planner: str = "embedded"
    #: task insertion only: the inserted actions, in plan order (empty for an ordinary plan)
    insertions: tuple[Insertion, ...] = ()

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED


def _grounding_errors() -> tuple[type[BaseException], ...]:
    from .grounding.model import GroundError, GroundMemout, GroundTimeout

    return (GroundTimeout, GroundMemout, GroundError, MemoryError)


#: what grounding raises when it stops (catch these, then call :func:`grounding_failed`)
GROUNDING_FAILURES: tuple[type[BaseException], ...] = _grounding_errors()


def parsing_stopped(outcome: str, stats: PlanStats, started: float,
                    memory_mb: float | None) -> PlanResult:
    """The result of a run that hit its deadline or memory budget (``outcome``: the
    :class:`~hddl.planner.limits.Stop` outcome) while reading or parsing the files it was
    given (the parser stops inside the loop that was running, see :mod:`hddl.parsing.limits`)."""
    return stopped_while(outcome, "parsing", stats, started, memory_mb)


def stopped_while(outcome: str, phase: str, stats: PlanStats, started: float,
                  memory_mb: float | None) -> PlanResult:
    """The TIMEOUT or MEMOUT result (``outcome``: ``timeout``, ``memout``, or ``oom`` when
    Python ran out of memory) of a run stopped in ``phase`` (``"parsing"``, ``"building the
    goal problem"``), with the time spent (``started``: its ``time.monotonic()``)."""
    import time

    stats.time_total = time.monotonic() - started
    if outcome == "oom":
        return PlanResult(PlanStatus.MEMOUT, message=f"out of memory while {phase}", stats=stats)
    if outcome == "memout":
        limit = f"{memory_mb:g} MiB" if memory_mb is not None else "the memory limit"
        return PlanResult(PlanStatus.MEMOUT, message=f"memory limit of {limit} exceeded while "
                          f"{phase}", stats=stats)
    return PlanResult(PlanStatus.TIMEOUT, message=f"timeout while {phase}", stats=stats)


def grounding_failed(exc: BaseException, stats: PlanStats, started: float,
                     memory_mb: float | None) -> PlanResult:
    """The result of a run whose grounding raised ``exc`` (one of :data:`GROUNDING_FAILURES`),
    with the time spent (``started``: its ``time.monotonic()``)."""
    import time

    from .grounding.model import GroundMemout, GroundTimeout

    stats.time_ground = stats.time_total = time.monotonic() - started
    if isinstance(exc, GroundTimeout):
        return PlanResult(PlanStatus.TIMEOUT, message="timeout while grounding", stats=stats)
    if isinstance(exc, GroundMemout):
        limit = f"{memory_mb:g} MiB" if memory_mb is not None else "the memory limit"
        return PlanResult(PlanStatus.MEMOUT, message=f"memory limit of {limit} exceeded while "
                          "grounding", stats=stats)
    if isinstance(exc, MemoryError):
        return PlanResult(PlanStatus.MEMOUT, message="out of memory while grounding", stats=stats)
    return PlanResult(PlanStatus.ERROR, message=str(exc), stats=stats)
