"""HTN-Maker: learning HTN methods from plan traces and annotated tasks.

After Hogg, Muñoz-Avila and Kuter, *HTN-Maker: Learning HTNs with Minimal Additional Knowledge
Engineering Required* (AAAI 2008).  Input: a PDDL domain, annotated tasks (each with a
precondition and an effect) and traces (an initial state and an action sequence); output: a valid
HDDL domain with the domain's actions, the tasks and the learned methods.

The stages, one module each:

1. :mod:`.traces` — the demonstrations and the actions' ground semantics;
2. :mod:`.extraction` — HTN-Maker's goal regression: candidate segments per achievement point;
3. :mod:`.lifting` — objects to variables;
4. :mod:`.generalise` — merging: subsumption up to object roles, optional subtasks and
   independent reorderings;
5. :mod:`.pruning` — replaying the demonstrations with the learned domain: a soundness check,
   and the methods the replays need (the others are pruned).

A base method per task (precondition: the task's effect, no subtasks) ends recursion.

>>> import hddl
>>> from vision2htn.learners.htn_maker import Trace, learn
>>> # see tests/test_htn_maker.py for complete examples
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hddl.ast import Domain, Method, Plan, Task, TaskAnnotations, TaskNetwork, Var, key

from .explanation import Explanation, explain
from .extraction import Candidate, HTNMakerOptions, Session
from .generalise import Learned, merge, tail_recursive
from .lifting import lift
from .pruning import Replay, ReplayStatus, replay
from .traces import LearnerError, Trace, trace_from_json

__all__ = [
    "LEARNER",
    "Explanation",
    "HTNMakerLearner",
    "HTNMakerOptions",
    "LearnReport",
    "LearnerError",
    "Replay",
    "ReplayStatus",
    "Trace",
    "learn",
    "learn_with_report",
    "trace_from_json",
]


@dataclass
class LearnReport:
    """What :func:`learn_with_report` did: the domain and the counts of each stage."""

    domain: Domain
    #: candidate segments found by the regression
    candidates: int = 0
    #: learned methods after merging (base methods not counted)
    merged: int = 0
    #: learned methods in the domain (after pruning)
    kept: int = 0
    #: the replays of the demonstrations with the merged domain (before pruning)
    replays: list[Replay] = field(default_factory=list)

    @property
    def unsound(self) -> list[Replay]:
        """Demonstrations that named their goal and that the learned domain neither explains
        (their own decomposition did not verify) nor solved by search."""
        return [r for r in self.replays if r.status is ReplayStatus.FAILED and not r.explained]

    @property
    def unexplained(self) -> list[Replay]:
        """Demonstrations that named their goal and whose own decomposition (built from the
        segments the learner recognised) did not verify against the learned domain."""
        return [r for r in self.replays if r.status is not ReplayStatus.NO_GOAL and not r.explained]

    @property
    def unsolved(self) -> list[Replay]:
        """Demonstrations that named their goal and that the replay's search did not solve
        within its node budget (they may still be explained)."""
        return [r for r in self.replays if r.status is ReplayStatus.FAILED]


def _base_methods(task_list: Sequence[Task]) -> list[Method]:
    return [
        Method(
            f"m-{t.name}-done",
            t.parameters,
            t.name,
            tuple(Var(p.name) for p in t.parameters),
            TaskNetwork((), (), None, True),
            t.effect,
            comments=("base case: the task's effect already holds",),
        )
        for t in task_list
        if t.effect is not None
    ]


def _order_key(it: Learned) -> tuple[Any, ...]:
    """Per task: tail-recursive twins first, then by support (the demonstrated segments a
    method explains), shorter before longer, then by subtask names (deterministic)."""
    return (it.task, not it.tail, -it.support, len(it.steps), it.steps, it.sources[:1])


def _named(learned: Sequence[Learned]) -> list[tuple[str, Learned]]:
    counters: dict[str, int] = {}
    out: list[tuple[str, Learned]] = []
    for it in sorted(learned, key=_order_key):
        n = counters[it.task] = counters.get(it.task, 0) + 1
        out.append((f"m-{it.method.task}-{n}", it))
    return out


def _build(domain: Domain, task_list: Sequence[Task], learned: Sequence[Learned], name: str | None) -> tuple[Domain, dict[str, Learned]]:
    """The HDDL domain of the learned methods, and which method name is which item."""
    methods = _base_methods(task_list)
    named = _named(learned)
    for mname, it in named:
        m = it.method
        shown = it.sources[:3]
        more = f" and {len(it.sources) - 3} more" if len(it.sources) > 3 else ""
        methods.append(
            Method(
                mname,
                m.parameters,
                m.task,
                m.task_args,
                m.network,
                m.precondition,
                comments=(
                    *m.comments[:1],
                    f"explains {it.support} demonstrated segment(s): {'; '.join(shown)}{more}",
                ),
            )
        )
    out_tasks = tuple(
        Task(t.name, t.parameters, comments=("ROOT TASK",) if t.effect is not None else ())
        for t in task_list
    )
    requirements = list(domain.requirements)
    for r in (":hierarchy", ":typing", ":negative-preconditions", ":method-preconditions"):
        if key(r) not in {key(x) for x in requirements}:
            requirements.append(r)
    out = Domain(
        name or domain.name,
        tuple(requirements),
        domain.types,
        domain.constants,
        domain.predicates,
        domain.functions,
        out_tasks,
        tuple(methods),
        domain.actions,
        comments=(f"HTN-Maker methods learned by vision2htn: {len(learned)} method(s)",),
    )
    return out, dict(named)


def _trace_of(source: str) -> str:
    return source.split(", steps ")[0]


def learn_with_report(
    domain: Domain,
    tasks: TaskAnnotations | Sequence[Task],
    traces: Iterable[Trace],
    *,
    options: HTNMakerOptions | None = None,
    name: str | None = None,
) -> LearnReport:
    """:func:`learn`, with the counts of every stage and the demonstrations' replays."""
    opts = options or HTNMakerOptions()
    task_list = list(tasks.tasks if isinstance(tasks, TaskAnnotations) else tasks)
    annotations = tasks if isinstance(tasks, TaskAnnotations) else TaskAnnotations("tasks", tuple(task_list))
    trace_list = list(traces)
    session = Session(domain, task_list, opts)
    items: list[Learned] = []
    segments: list[list[Candidate]] = []
    for trace in trace_list:
        before = len(session.candidates)
        session.run_trace(trace)
        segments.append(session.candidates[before:])
        items.extend(Learned.make(lift(c, domain, trace.objects), c) for c in segments[-1])
    optional = {key(t.name): t for t in task_list if t.effect is not None} if opts.generalise else {}
    merged = merge(items, optional, reorder=opts.generalise)
    if opts.generalise:
        twins = [t for t in (tail_recursive(it, optional) for it in merged) if t is not None]
        merged = merge([*twins, *merged], optional, reorder=True)
    full, full_names = _build(domain, task_list, merged, name)
    report = LearnReport(full, len(session.candidates), len(merged), len(merged))
    if not opts.prune or not any(t.goal for t in trace_list):
        return report
    # each demonstration is replayed first with the methods the earlier replays used (what is
    # kept so far), then with each task's most general methods added (by support, then
    # shorter first): 1, 2, 4, ... per task until its plan is found.  Per task, so that a task
    # whose methods all explain few segments (Blocksworld's make-on-table) is not crowded out
    # by another task's many.  Small domains ground and search fast, and the plan then uses
    # methods already kept, or general ones, rather than long flat ones.  Every replay is
    # bounded by search expansions, never by the clock, so what is pruned is the same on every
    # machine and under any load
    ranked = sorted(merged, key=_generality)
    place: dict[int, int] = {}
    seen: dict[str, int] = {}
    for it in ranked:
        place[id(it)] = seen[it.task] = seen.get(it.task, 0) + 1
    widest = max(seen.values(), default=0)
    replays: list[Replay] = []
    used: set[int] = set()
    # which merged method explains each candidate segment: the demonstrations' own
    # decompositions are built from these (see .explanation)
    hosts = {id(c): it for it in merged for c in it.grounds}
    for trace, cands in zip(trace_list, segments, strict=True):
        # first the demonstration's own decomposition, checked by the verifier: when it
        # verifies, its methods explain the demonstration whatever a search finds, so they are
        # kept, and the replay below starts from them
        expl = explain(trace, cands, hosts, full, full_names, annotations)
        if expl.ok:
            used |= {id(it) for it in expl.items}
        k = 0 if used else 1
        while True:
            last = k >= widest
            chosen = [it for it in ranked if place[id(it)] <= k or id(it) in used]
            dom, names_k = _build(domain, task_list, chosen, name)
            budget = opts.replay_nodes if last else opts.replay_nodes // 4
            r = replay(dom, annotations, [trace], max_nodes=budget, search=opts.replay_search)[0]
            if r.status is not ReplayStatus.FAILED or last:
                break
            k = min(max(1, 2 * k), widest)
        r = dataclasses.replace(r, explained=expl.ok, explanation=expl.message,
                                decomposition=expl.plan if expl.ok else None)
        replays.append(r)
        used |= {id(names_k[m]) for m in r.methods if m in names_k}
    solved = {r.trace for r in replays if r.status is ReplayStatus.SOLVED or r.explained}
    # a trace that was neither solved nor explained, or that names no goal, keeps every method
    # learned from it: nothing shows which of them it needs
    kept = [it for it in merged if id(it) in used or {_trace_of(s) for s in it.sources} - solved]
    report.domain, kept_names = _build(domain, task_list, kept, name)
    # the explanations' decompositions, renamed to the pruned domain's method names (methods
    # are numbered per task, so pruning renames them)
    rename = {old: new for new, it in kept_names.items() for old, it2 in full_names.items() if it2 is it}
    report.replays = [
        dataclasses.replace(r, decomposition=_renamed(r.decomposition, rename)) if r.decomposition else r
        for r in replays
    ]
    report.kept = len(kept)
    return report


def _renamed(plan: Plan, rename: dict[str, str]) -> Plan:
    return dataclasses.replace(plan, decompositions=tuple(
        dataclasses.replace(d, method=rename.get(d.method, d.method)) for d in plan.decompositions))


def _generality(it: Learned) -> tuple[Any, ...]:
    """Most general first: by the demonstrated segments a method explains, then shorter first,
    then recursive ones (they reach beyond the demonstrated sizes).  Support comes before
    recursion: a long segment that merely contains another instance of its task (a
    ``fetch-item`` spanning two fetches) is recursive too, but it explains one segment, and
    ranking it first buried the short methods every plan needs (``fetch-item -> [go-to,
    pick-up-from-pile]``) behind thirty such segments."""
    recursive = it.tail or it.task in it.steps
    return (-it.support, len(it.steps), not recursive, _order_key(it))


def learn(
    domain: Domain,
    tasks: TaskAnnotations | Sequence[Task],
    traces: Iterable[Trace],
    *,
    options: HTNMakerOptions | None = None,
    name: str | None = None,
) -> Domain:
    """Learn methods for the annotated ``tasks`` from ``traces`` over the PDDL ``domain``.

    Returns an HDDL domain with the domain's types, predicates and actions, the tasks (without
    their annotations; the ones with effects marked ``; ROOT TASK``) and the learned methods, each
    commented with the trace segments it explains.  Raises :class:`LearnerError` on a trace that
    does not fit the domain.
    """
    return learn_with_report(domain, tasks, traces, options=options, name=name).domain


class HTNMakerLearner:
    """The learner behind ``model="htn-maker"`` in :func:`vision2htn.learn`.

    Demonstrations are rendered videos (states and actions perceived from the frames, the
    ``trace.json`` beside them naming the objects) or ``trace.json`` files.
    """

    name = "htn-maker"

    def check_inputs(self, demos: Sequence[str | Path], tasks: TaskAnnotations | None) -> str | None:
        """What makes a run impossible before it starts (``learn()`` raises it as a usage error,
        so no run folder is made): no annotated tasks, or no demonstration to learn from."""
        if tasks is None:
            return "htn-maker needs annotated tasks (--tasks / tasks=): it learns methods for them"
        if not demos:
            return ("htn-maker needs at least one demonstration (--demos / demos=): it learns "
                    "methods from demonstrated action sequences")
        return None

    def learn(
        self,
        demos: Sequence[str | Path],
        domain: Domain,
        tasks: TaskAnnotations | None,
        **options: Any,
    ) -> Domain:
        problem = self.check_inputs(demos, tasks)
        if problem is not None or tasks is None:
            raise LearnerError(problem or "htn-maker needs annotated tasks")
        from vision2htn.perceive import traces_for_demos

        traces = traces_for_demos(demos, domain, perceive=bool(options.get("perceive", True)))
        return learn(domain, tasks, traces)


LEARNER = HTNMakerLearner()
