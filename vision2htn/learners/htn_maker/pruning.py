"""Replay and pruning: every demonstration that names its goal is planned again with the
learned methods (the goal mapped onto the annotated tasks by :func:`hddl.goal_problem`), each
plan verified with :func:`hddl.verify`.  A demonstration the learned domain cannot solve is a
soundness failure of the learner and is reported; the methods the replays' plans use are the
ones the demonstrations need, and the others — covered in practice by more general ones the
planner preferred — can be pruned."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import hddl
from hddl.ast import And, Domain, Parameter, Plan, Problem, TaskAnnotations

from .traces import Trace

__all__ = ["Replay", "ReplayStatus", "demo_problem", "replay"]


class ReplayStatus(str, enum.Enum):
    """How a demonstration's replay ended."""

    SOLVED = "solved"  # planned and verified
    FAILED = "failed"  # unsolvable, out of nodes, or the plan did not verify
    NO_GOAL = "no-goal"  # the trace does not name its goal: nothing to replay


@dataclass(frozen=True)
class Replay:
    """One demonstration planned again with a learned domain."""

    trace: str
    status: ReplayStatus
    #: names of the methods the plan's decomposition uses
    methods: frozenset[str] = frozenset()
    #: the number of actions of the plan, and of the demonstration
    plan_length: int | None = None
    demo_length: int = 0
    message: str = ""
    #: the planner's search expansions (what the node budget bounds)
    nodes: int = 0
    #: the demonstration's own decomposition (built from the learner's segments, see
    #: :mod:`.explanation`) verified against the learned domain, whatever the search found
    explained: bool = False
    #: why it did not verify (empty when it did)
    explanation: str = ""
    #: that decomposition (plan and decomposition lines, over the learned domain's method
    #: names) when it verified
    decomposition: Plan | None = None


def demo_problem(trace: Trace, domain: Domain) -> Problem | None:
    """The PDDL problem a trace demonstrates (its objects, initial state and goal), or None
    when the trace does not name its goal."""
    if not trace.goal:
        return None
    objects = tuple(Parameter(o, t) for o, t in trace.objects.items())
    return Problem(trace.name, domain.name, (), objects, None, trace.init, And(trace.goal))


def replay(
    domain: Domain,
    tasks: TaskAnnotations,
    traces: Sequence[Trace],
    *,
    max_nodes: int = 320_000,
    search: str = "auto",
) -> list[Replay]:
    """Plan each demonstrated problem with ``domain``; see the module documentation.

    Each plan is bounded by ``max_nodes`` search expansions and no deadline (``hddl.plan``
    with ``timeout=None``; the portfolio then shares expansions), so a replay's verdict and plan
    — and so what the learner prunes — are the same on every machine and under any load."""
    out: list[Replay] = []
    for trace in traces:
        problem = demo_problem(trace, domain)
        if problem is None:
            out.append(Replay(trace.name, ReplayStatus.NO_GOAL, demo_length=len(trace.actions)))
            continue
        try:
            gp = hddl.build_goal_problem(domain, problem, tasks=tasks)
        except hddl.GoalProblemError as exc:
            out.append(Replay(trace.name, ReplayStatus.FAILED, demo_length=len(trace.actions),
                              message=f"no goal problem: {exc}"))
            continue
        result = hddl.plan(gp.domain, gp.problem, timeout=None, max_nodes=max_nodes, search=search)
        nodes = result.stats.nodes_expanded
        if result.plan is None:
            out.append(Replay(trace.name, ReplayStatus.FAILED, demo_length=len(trace.actions),
                              message=f"{result.status.value}: {result.message}", nodes=nodes))
            continue
        report = hddl.verify(gp.domain, gp.problem, result.plan)
        if not report.ok:
            out.append(Replay(trace.name, ReplayStatus.FAILED, demo_length=len(trace.actions),
                              message=f"the plan does not verify: {report.to_text()}", nodes=nodes))
            continue
        used = frozenset(d.method for d in result.plan.decompositions)
        out.append(Replay(trace.name, ReplayStatus.SOLVED, used, len(result.plan.steps), len(trace.actions),
                          nodes=nodes))
    return out
