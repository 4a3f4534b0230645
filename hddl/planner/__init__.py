"""The embedded HTN planner: reachability-pruned grounding, then progression search.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (p))
...   (:task t) (:method m :parameters () :task (t) :ordered-subtasks (a))
...   (:action a :parameters () :precondition (not (p)) :effect (p)))''')
>>> p = hddl.parse_problem('(define (problem q) (:domain d) (:htn :subtasks (t)) (:init) (:goal (p)))')
>>> r = hddl.plan(d, p, timeout=10)
>>> r.status.value, r.plan.actions
('solved', [('a', ())])

See ``docs/planner.md`` for the design.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..ast import Decomposition, Domain, Plan, PlanStep, Problem
from ..diagnostics import ParseError
from ..runtime import paused_gc
from .grounding import GroundModel, ground, is_part
from .limits import INF, Limits, Stop, clock_named
from .result import (
    GROUNDING_FAILURES,
    Insertion,
    PlanResult,
    PlanStats,
    PlanStatus,
    grounding_failed,
    parsing_stopped,
)
from .search import Op, Outcome
from .search import search as _search

__all__ = ["Insertion", "PlanResult", "PlanStats", "PlanStatus", "build_plan", "plan"]

SEARCHES = ("auto", "dfs", "gbfs", "gbfs-rc", "tabled", "orbit")


def _load(obj: Domain | Problem | str | Path, kind: str, limits: Limits) -> Domain | Problem:
    """The AST of ``obj``: a node as is, else read and parsed from text or a path within
    ``limits`` (:class:`Stop` when one is hit)."""
    if isinstance(obj, (Domain, Problem)):
        return obj
    from ..parsing import parse_domain, parse_problem

    if kind == "domain":
        return parse_domain(obj, limits=limits)
    return parse_problem(obj, limits=limits)


def load_within(
    domain: Domain | str | Path, problem: Problem | str | Path, limits: Limits
) -> tuple[Domain, Problem] | str:
    """The domain and problem of a run, parsed within its ``limits``: the nodes, or the outcome
    (``timeout``, ``memout``; ``oom`` when Python ran out of memory) of the limit hit while
    reading or parsing them (the parser
    reports its work every few thousand tokens; see :mod:`hddl.parsing.limits`).  Bad input
    raises :class:`~hddl.ParseError` or ``OSError``."""
    try:
        d = _load(domain, "domain", limits)
        p = _load(problem, "problem", limits)
    except Stop as stop:
        return stop.outcome
    except MemoryError:
        return "oom"
    assert isinstance(d, Domain) and isinstance(p, Problem)
    if not (isinstance(domain, Domain) and isinstance(problem, Problem)):
        # the end of the phase: a limit hit by the last few thousand tokens is parsing's too
        stopped = limits.stopped()
        if stopped is not None:
            return stopped
    return d, p


def plan(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    *,
    timeout: float | None = 60,
    memory_mb: float | None = None,
    search: str = "auto",
    insertion: bool = False,
    max_insertions: int | None = None,
    max_nodes: int | None = None,
    clock: str = "wall",
) -> PlanResult:
    """Solve ``problem`` over ``domain`` within ``timeout`` seconds: reading and parsing them
    (when given as paths or text: the parser stops inside its loops, TIMEOUT or MEMOUT "while
    parsing"), grounding and search included.

    ``search``: ``"auto"`` (a portfolio: depth-first, greedy best-first on two heuristics
    — the state-aware one and the relaxed composition's — and, on totally ordered models,
    tabled and orbit search, at equal CPU time), ``"dfs"``, ``"gbfs"``, ``"gbfs-rc"``
    (greedy best-first on the relaxed composition's FF estimate, PANDA's rc2) or
    ``"tabled"`` or ``"orbit"`` (totally ordered models only; orbit search alone proves
    unsolvability or gives up with TIMEOUT saying why).  ``memory_mb`` is a budget in MiB:
    what the run may add to the resident memory in use when it starts (memory the caller holds
    is not charged), checked in every phase (MEMOUT; see :mod:`hddl.planner.limits`).
    ``max_nodes`` bounds the search expansions (table computations included): when it runs out
    the status is NODE_LIMIT.  ``timeout=None`` sets
    no deadline; the portfolio then shares expansions instead of CPU time, so with
    ``max_nodes`` a run is the same on every machine — what tests should use.  Never raises
    for bad input: the status is ERROR with a message.

    ``clock`` is what ``timeout`` counts: ``"wall"`` (elapsed time, the default) or ``"cpu"``
    (the CPU time of this process, :func:`time.process_time`), which does not run while the
    process waits for a core, so on a loaded machine the verdict is the one an idle machine
    gives — what a benchmark or study on a shared machine wants.  The statistics' times stay
    elapsed times.

    ``insertion=True`` plans with task insertion (TIHTN): besides the actions the hierarchy
    produces, any action may be inserted anywhere; the plan found inserts the fewest (at most
    ``max_insertions``, ``None``: no bound), and ``result.insertions`` names them and where they
    run.  ``search`` is ignored then (see :mod:`hddl.planner.insertion`); ``max_nodes`` bounds
    the insertion search's expansions too (NODE_LIMIT when used up, with the proven lower bound
    on the insertions in the message).

    >>> import hddl
    >>> d = hddl.parse_domain('(define (domain d) (:task t) (:method m :parameters () :task (t) :subtasks ()))')
    >>> p = hddl.parse_problem('(define (problem q) (:domain d) (:htn :subtasks (t)))')
    >>> hddl.plan(d, p).status.value
    'solved'
    """
    with paused_gc():
        if insertion:
            from .insertion import plan_with_insertion

            return plan_with_insertion(
                domain,
                problem,
                timeout=timeout,
                memory_mb=memory_mb,
                max_insertions=max_insertions,
                max_nodes=max_nodes,
                clock=clock,
            )
        return _plan(domain, problem, timeout, memory_mb, search, max_nodes, clock)


def _plan(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    timeout: float | None,
    memory_mb: float | None,
    search: str,
    max_nodes: int | None,
    clock: str = "wall",
) -> PlanResult:
    t0 = time.monotonic()
    stats = PlanStats(search=search)
    if search not in SEARCHES:
        return PlanResult(
            PlanStatus.ERROR, message=f"unknown search {search!r} (one of {', '.join(SEARCHES)})"
        )
    try:
        now = clock_named(clock)
    except ValueError as exc:
        return PlanResult(PlanStatus.ERROR, message=str(exc), stats=stats)
    deadline = INF if timeout is None else now() + max(0.0, float(timeout))
    limits = Limits(deadline, memory_mb, max_nodes, clock=now)
    try:
        loaded = load_within(domain, problem, limits)
    except (ParseError, OSError) as exc:
        return PlanResult(PlanStatus.ERROR, message=str(exc), stats=stats)
    if isinstance(loaded, str):
        return parsing_stopped(loaded, stats, t0, memory_mb)
    d, p = loaded
    try:
        model = ground(d, p, limits=limits)
    except GROUNDING_FAILURES as exc:
        return grounding_failed(exc, stats, t0, memory_mb)
    t1 = time.monotonic()
    stats.time_ground = t1 - t0
    stats.facts = len(model.facts)
    stats.ground_actions = sum(1 for a in model.actions if not a.hidden)
    stats.ground_tasks = len(model.tasks) - 1
    stats.ground_methods = sum(1 for m in model.methods if m.task != model.top)
    stats.extra.update({k: v for k, v in model.stats.items()})
    stats.extra["total_order"] = model.total_order
    if search in ("tabled", "orbit") and not model.total_order:
        stats.time_total = time.monotonic() - t0
        return PlanResult(
            PlanStatus.ERROR,
            message=f"the {search} search needs a totally ordered model (methods and network)",
            stats=stats,
        )
    try:
        res = _search(model, limits, search)
    except MemoryError:
        res = None
    t2 = time.monotonic()
    stats.nodes_expanded = limits.expanded
    stats.nodes_generated = limits.generated
    stats.time_search = t2 - t1
    stats.time_total = t2 - t0
    if res is None:
        return PlanResult(PlanStatus.MEMOUT, message="out of memory during search", stats=stats)
    stats.search = res.search or search
    if res.outcome == Outcome.SOLVED:
        built = build_plan(model, res.ops, res.total_order)
        stats.extra["plan_length"] = len(built.steps)
        return PlanResult(PlanStatus.SOLVED, built, stats=stats)
    status = {
        Outcome.UNSOLVABLE: PlanStatus.UNSOLVABLE,
        Outcome.TIMEOUT: PlanStatus.TIMEOUT,
        Outcome.MEMOUT: PlanStatus.MEMOUT,
        Outcome.NODE_LIMIT: PlanStatus.NODE_LIMIT,
    }.get(res.outcome, PlanStatus.TIMEOUT)
    message = {
        PlanStatus.UNSOLVABLE: "no plan exists (the search space was exhausted)",
        PlanStatus.TIMEOUT: f"no plan found within {timeout:g} s{_of(clock)}"
        if timeout is not None else "",
        PlanStatus.MEMOUT: f"memory limit of {memory_mb:g} MiB exceeded while searching"
        if memory_mb is not None else "out of memory while searching",
        PlanStatus.NODE_LIMIT: f"no plan found within {max_nodes} expansions",
    }[status]
    if status is PlanStatus.TIMEOUT and res.note:
        message = res.note
    return PlanResult(status, message=message, stats=stats)


def _of(clock: str) -> str:
    """What a time limit counts, said after its seconds: nothing for wall time."""
    return " of CPU time" if clock == "cpu" else ""


def build_plan(model: GroundModel, ops: list[Op], total_order: bool) -> Plan:
    """Turn a search path into an IPC 2020 plan: steps numbered 0.. in execution order, then
    the compound tasks in decomposition order; method-precondition actions are left out."""
    na = len(model.actions)
    task_of: dict[int, int] = {0: model.top}
    steps: list[tuple[int, int]] = []  # (occ, action)
    decs: list[tuple[int, int, tuple[int, ...]]] = []  # (occ, method, children)
    counter = 1
    if total_order:
        front: list[int] = [0]
        for op in ops:
            occ = front.pop(0)
            if op[0] == "a":
                steps.append((occ, task_of[occ]))
            else:
                mi = op[1]
                m = model.methods[mi]
                kids = tuple(range(counter, counter + len(m.subtasks)))
                counter += len(kids)
                for k, s in zip(kids, m.subtasks, strict=True):
                    task_of[k] = s
                decs.append((occ, mi, kids))
                front[0:0] = kids
    else:
        for op in ops:
            if op[0] == "a":
                assert len(op) == 3
                steps.append((op[1], op[2]))
                task_of[op[1]] = op[2]
            else:
                assert len(op) == 4
                _, occ, mi, kids = op
                m = model.methods[mi]
                for k, s in zip(kids, m.subtasks, strict=True):
                    task_of[k] = s
                decs.append((occ, mi, kids))
    ids: dict[int, int] = {}
    out_steps: list[PlanStep] = []
    for occ, a in steps:
        act = model.actions[a]
        if act.hidden:
            continue
        ids[occ] = len(ids)
        out_steps.append(PlanStep(ids[occ], act.name, act.args))
    # a split-off part task (grounding.split) is no task of the domain: its children take
    # its place among its parent's
    part = {occ for occ, _, _ in decs if occ != 0 and is_part(model.tasks[task_of[occ] - na].name)}
    kids_of = {occ: kids for occ, _, kids in decs}
    for occ, _, _ in decs:
        if occ != 0 and occ not in part:
            ids[occ] = len(ids)

    def shown(kids: tuple[int, ...]) -> list[int]:
        # iterative (a recursive closure would be a reference cycle: plan() pauses the
        # cyclic collector)
        out: list[int] = []
        todo = list(reversed(kids))
        while todo:
            k = todo.pop()
            if k in part:
                todo.extend(reversed(kids_of[k]))
            elif k in ids:
                out.append(ids[k])
        return out

    roots: tuple[int, ...] = ()
    out_decs: list[Decomposition] = []
    for occ, mi, kids in decs:
        if occ in part:
            continue
        visible = tuple(shown(kids))
        if occ == 0:
            roots = visible
            continue
        t = model.tasks[task_of[occ] - na]
        out_decs.append(Decomposition(ids[occ], t.name, t.args, model.methods[mi].name, visible))
    return Plan(tuple(out_steps), roots, tuple(out_decs))
