"""Where units of work run: processes on this machine (``local``, the default) or a Dask cluster
(``dask``: a ``LocalCluster`` started for the run, or an existing scheduler).

A *unit* is one self-contained piece of work — one (domain, problem) planner run of an
evaluation — given to a module-level function that is pickled by name.  Every executor gives
the same guarantees, so evaluation code never cares where it runs:

- each unit has a hard limit (seconds): a unit still running past it is stopped (its process is
  killed) and reported :attr:`OutcomeKind.OVERDUE`; the function's own limits (the planner's
  timeout and memory bound) act first, from inside;
- a unit whose worker process dies is run once more; a second death is reported
  :attr:`OutcomeKind.LOST` with the reason, and so is a unit that cannot be run at all (a Dask
  cluster left without workers that cannot get any back): no executor waits for ever;
- every unit is reported exactly once, on the calling thread, as it finishes; the caller
  journals it (the journal stays the single source of truth, so a run interrupted on one
  executor resumes on another).

>>> from vision2htn.executors import EXECUTORS, Unit
>>> sorted(EXECUTORS)
['dask', 'inline', 'local']
>>> Unit(index=0, payload="p", limit=5.0).index
0
"""

from __future__ import annotations

import enum
import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = [
    "EXECUTORS",
    "Executor",
    "ExecutorError",
    "Outcome",
    "OutcomeKind",
    "Unit",
    "get_executor",
]

P = TypeVar("P")
R = TypeVar("R")

#: executor name -> "module:CLASS" (imported on use: Dask is an optional extra)
EXECUTORS: dict[str, str] = {
    "local": "vision2htn.executors.local:LocalExecutor",
    "dask": "vision2htn.executors.dask:DaskExecutor",
    #: in this process, one unit after the other (inside a worker)
    "inline": "vision2htn.executors.inline:InlineExecutor",
}


class ExecutorError(RuntimeError):
    """The executor could not start (workers that cannot start, an unreachable scheduler, Dask
    not installed); the message says which and what to do."""


class OutcomeKind(str, enum.Enum):
    #: the function returned; ``value`` is its result
    DONE = "done"
    #: the function raised; ``message`` names the exception
    FAILED = "failed"
    #: the worker process died twice while running the unit (killed, out of memory), or no
    #: worker could run it (``message`` says which)
    LOST = "lost"
    #: the unit ran past its hard limit and was stopped
    OVERDUE = "overdue"


@dataclass(frozen=True, slots=True)
class Unit(Generic[P]):
    """One unit of work: ``index`` identifies it to the caller, ``limit`` is its hard limit in
    seconds of running time (queueing not counted)."""

    index: int
    payload: P
    limit: float


@dataclass(frozen=True, slots=True)
class Outcome(Generic[R]):
    kind: OutcomeKind
    value: R | None = None
    message: str = ""
    #: seconds the unit ran (for OVERDUE: until it was stopped)
    seconds: float = 0.0


OnOutcome = Callable[[Unit[Any], Outcome[Any]], None]


class Executor(ABC):
    """Runs units of work; see the module docstring for the guarantees."""

    name: str = ""

    @abstractmethod
    def run(self, fn: Callable[[Any], Any], units: Sequence[Unit[Any]],
            on_outcome: OnOutcome) -> None:
        """Run ``fn(unit.payload)`` for every unit; call ``on_outcome`` once per unit, on the
        calling thread, as each finishes.  Returns when all are reported."""

    def close(self) -> None:  # noqa: B027 - executors without resources need no close
        """Release the workers (a cluster this executor started is shut down)."""

    def describe(self) -> str:
        """One line for progress output: where the work runs."""
        return self.name

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def get_executor(spec: str | Executor | None = None, *, workers: int | None = None,
                 scheduler: str | None = None, client: Any = None) -> Executor:
    """An executor by name (``"local"``, ``"dask"``), or ``spec`` itself when it is one.

    ``scheduler`` (``tcp://HOST:PORT``) or ``client`` (a ``distributed.Client``) imply
    ``dask``; without them ``dask`` starts a ``LocalCluster`` of ``workers`` processes.

    >>> get_executor("local", workers=2).describe()
    'local: 2 process(es)'
    """
    if isinstance(spec, Executor):
        return spec
    name = spec or ("dask" if scheduler is not None or client is not None else "local")
    target = EXECUTORS.get(name)
    if target is None:
        raise ExecutorError(f"unknown executor {name!r} (expected one of "
                            f"{', '.join(sorted(EXECUTORS))})")
    module, _, attr = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        raise ExecutorError(f"the {name} executor needs {exc.name or 'a missing package'}: "
                            f'install it with python -m pip install "vision2htn[{name}]"') from None
    if name == "dask":
        return cls(workers=workers, scheduler=scheduler, client=client)  # type: ignore[no-any-return]
    if scheduler is not None or client is not None:
        raise ExecutorError("a scheduler or client is for the dask executor")
    return cls(workers=workers)  # type: ignore[no-any-return]
