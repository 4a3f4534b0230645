"""The demonstration's own decomposition: built from the segments the learner recognised, not
searched for by a planner.

The regression knows, by construction, which candidate segment explains each task instance of
a trace, and merging knows which learned method took over each candidate.  So a demonstration
whose goal is known can be explained without search: each task of the goal problem's initial
network is refined by the method that explains the segment achieving it in the trace, bound to
the segment's objects; its subtasks are the segment's actions and the recognised task instances
it used (each explained the same way), and an optional subtask of a merged method (its effect
already held) is refined by the task's base method.  The choices (which segment of an
instance, which alignment of a merged method) are tried depth first with backtracking, bounded
(``_MAX_ATTEMPTS``), tracking the state of the actions placed so far.  The result — the plan of those actions in
decomposition order and the decomposition — is checked by :func:`hddl.verify` against the
learned domain: when it verifies, the domain provably explains the demonstration, whatever a
planner's search would find within its budget, and the methods it uses must be kept by pruning.
When it does not verify, some learned method does not fit the segment it came from (a
precondition regressed or lifted wrongly): a learning bug, reported with the verifier's text.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import hddl
from hddl.ast import Decomposition, Domain, Plan, PlanStep, Task, key

from .extraction import Candidate
from .generalise import Learned, _bind, _effect_literals, _embeddings, _permutations, _terms
from .traces import GroundAtom, Literal, Schemas, Trace, holds_literals

__all__ = ["Explanation", "explain"]

#: at most this many candidate segments are tried per task instance, and in all
_MAX_TRIES = 64
_MAX_ATTEMPTS = 20_000
#: at most this many complete decompositions are given to the verifier
_MAX_VERIFIES = 8


@dataclass
class Explanation:
    """A demonstration's own decomposition, and whether it verified."""

    trace: str
    #: the plan (the trace's actions in decomposition order) with its decomposition; None when
    #: some task of the initial network has no explaining segment
    plan: Plan | None = None
    #: the verifier accepted plan and decomposition against the learned domain
    ok: bool = False
    #: the learned methods the decomposition uses (their items, identity-compared)
    items: list[Learned] = field(default_factory=list)
    message: str = ""


def trace_states(trace: Trace, sch: Schemas) -> list[frozenset[GroundAtom]]:
    """The states a trace passes through (the trace has been checked by extraction)."""
    state = frozenset((key(a.predicate), tuple(key(x.name) for x in a.args)) for a in trace.init)
    out = [state]
    for name, args in trace.actions:
        a = sch.action(name)
        adds, dels = sch.effects(a.effect, sch.bind(a, args), state)
        state = frozenset((state - dels) | adds)
        out.append(state)
    return out


def _alignments(host: Learned, cand: Candidate) -> list[list[int | None]]:
    """Ways to place the candidate's steps onto the host's subtasks: position ``k`` of the
    host's subtasks holds the candidate's step ``order[k]``, or None (an optional subtask)."""
    steps = tuple(key(s.name) for s in cand.steps)
    out: list[list[int | None]] = []
    n = len(host.steps)
    if host.steps == steps:
        out.append(list(range(n)))
    if n > len(steps):
        for pos in _embeddings(host.steps, steps):
            order: list[int | None] = [None] * n
            for i, k in enumerate(pos):
                order[k] = i
            out.append(order)
    if n == len(steps):
        for perm in _permutations(host.steps, steps):
            order = [None] * n
            for i, k in enumerate(perm):
                order[k] = i
            out.append(order)
    return out


def _binding(host: Learned, cand: Candidate, order: Sequence[int | None],
             optional: Mapping[str, Task]) -> dict[str, str] | None:
    """The host's variables bound to the candidate's objects under an alignment, or None."""
    terms = _terms(host.method)
    sigma: dict[str, str] = {}
    if len(terms[0]) != len(cand.task_args):
        return None
    if not all(_bind(sigma, x, y) for x, y in zip(terms[0], cand.task_args, strict=True)):
        return None
    todo: list[Literal] = list(host.pre)
    for k, i in enumerate(order):
        gs = terms[k + 1]
        if i is None:
            task = optional.get(host.steps[k])
            if task is None or len(task.parameters) != len(gs):
                return None
            todo.extend(_effect_literals(task, gs))
            continue
        ss = cand.steps[i].args
        if len(gs) != len(ss) or not all(_bind(sigma, x, y) for x, y in zip(gs, ss, strict=True)):
            return None
    return _first_match(todo, frozenset(cand.pre), sigma)


def _first_match(todo: Sequence[Literal], spec: frozenset[Literal], sigma: dict[str, str]) -> dict[str, str] | None:
    by_pred: dict[tuple[bool, str, int], list[tuple[str, ...]]] = {}
    for pos, pred, args in spec:
        by_pred.setdefault((pos, pred, len(args)), []).append(args)
    for v in by_pred.values():
        v.sort()
    items = sorted(todo, key=lambda lit: len(by_pred.get((lit[0], lit[1], len(lit[2])), ())))

    def go(i: int, sg: dict[str, str]) -> dict[str, str] | None:
        if i == len(items):
            return sg
        pos, pred, args = items[i]
        for cand in by_pred.get((pos, pred, len(args)), ()):
            nxt = dict(sg)
            if all(_bind(nxt, x, y) for x, y in zip(args, cand, strict=True)):
                found = go(i + 1, nxt)
                if found is not None:
                    return found
        return None

    return go(0, dict(sigma))


#: what the builder must restore when an alternative is undone
_Mark = tuple[int, int, frozenset[int], tuple[tuple[int, Learned], ...], int, frozenset[GroundAtom]]


class _Builder:
    """Builds the decomposition depth first, every choice (a segment, an alignment) undone when
    the next alternative is asked for; the state of the actions placed so far is tracked, so
    that a segment is only placed where its method's precondition and its actions hold."""

    def __init__(self, trace: Trace, candidates: Sequence[Candidate], hosts: Mapping[int, Learned],
                 names: Mapping[int, str], domain: Domain, optional: Mapping[str, Task],
                 sch: Schemas, init: frozenset[GroundAtom]) -> None:
        self.trace = trace
        self.sch = sch
        #: the state the decomposition's actions reach so far (actions in decomposition order)
        self.state = init
        self.attempts = 0
        self.by_instance: dict[tuple[str, tuple[str, ...]], list[Candidate]] = {}
        for c in candidates:
            self.by_instance.setdefault((key(c.task.name), c.task_args), []).append(c)
        self.hosts = hosts
        self.names = names
        self.optional = optional
        self.tasks = {key(t.name): t.name for t in domain.tasks}
        self.base = {key(m.task): m.name for m in domain.methods if m.name.endswith("-done")
                     and not m.network.subtasks}
        self.spell = {key(o): o for o in trace.objects}
        self.decomps: list[Decomposition] = []
        self.leaves: list[int] = []  # trace action indices, in decomposition order
        self.used: set[int] = set()
        self.items: dict[int, Learned] = {}
        self.next_id = 0

    def _mark(self) -> _Mark:
        return (len(self.decomps), len(self.leaves), frozenset(self.used), tuple(self.items.items()),
                self.next_id, self.state)

    def _restore(self, mark: _Mark) -> None:
        decomps, leaves, used, items, self.next_id, self.state = mark
        del self.decomps[decomps:]
        del self.leaves[leaves:]
        self.used = set(used)
        self.items = dict(items)

    def _new_id(self) -> int:
        self.next_id += 1
        return self.next_id - 1

    def _args(self, args: Sequence[str]) -> tuple[str, ...]:
        return tuple(self.spell.get(a, a) for a in args)

    def _spent(self) -> bool:
        self.attempts += 1
        return self.attempts > _MAX_ATTEMPTS

    def base_node(self, task: str, args: Sequence[str]) -> Iterator[int]:
        """The task's base method where its effect holds already."""
        m = self.base.get(key(task))
        t = self.optional.get(key(task))
        if m is None or t is None or not holds_literals(_effect_literals(t, args), self.state):
            return
        mark = self._mark()
        i = self._new_id()
        self.decomps.append(Decomposition(i, self.tasks.get(key(task), task), self._args(args), m, ()))
        yield i
        self._restore(mark)

    def instance(self, task: str, args: tuple[str, ...], end: int | None, start: int | None) -> Iterator[int]:
        """Decomposition nodes for a task instance, one after the other (each undone when the
        next is asked for): by the segments of the instance that end where the parent's step
        ended, the parent's own segment first, then the wider ones (the tightest segment may
        start from a state the parent's regression did not need -- the cook at the pile before
        ``fetch-item``, which the task's annotation does not promise -- and a wider one takes
        the walk there in).  ``end`` None: any segment of the instance (a task of the initial
        network), the latest achievement first (the goal must hold at the end), then the
        widest (it must start where the decomposition's actions so far lead)."""
        cands = [c for c in self.by_instance.get((key(task), args), ())
                 if end is None or (c.end == end and start is not None and c.start <= start)]
        if end is None:
            cands.sort(key=lambda c: (-c.end, c.start))
        else:
            cands.sort(key=lambda c: (c.start != start, -c.start))
        for c in cands[:_MAX_TRIES]:
            yield from self.candidate(c)

    def candidate(self, c: Candidate) -> Iterator[int]:
        host = self.hosts.get(id(c))
        if host is None or id(host) not in self.names:
            return
        for order in _alignments(host, c):
            if self._spent():
                return
            sigma = _binding(host, c, order, self.optional)
            # the host's precondition (not the segment's own, which may be stricter: the host
            # is the merged, more general method) must hold where the decomposition has got to
            if sigma is None or not holds_literals(
                    {(pos, p, tuple(sigma.get(a, a) for a in args)) for pos, p, args in host.pre}, self.state):
                continue
            yield from self._node(host, c, order, sigma)

    def _node(self, host: Learned, c: Candidate, order: Sequence[int | None], sigma: Mapping[str, str]) -> Iterator[int]:
        mark = self._mark()
        i = self._new_id()
        slot = len(self.decomps)
        self.decomps.append(Decomposition(i, "", (), ""))  # filled in once the children are
        terms = _terms(host.method)

        def children(k: int, acc: list[int]) -> Iterator[list[int]]:
            if k == len(order):
                yield acc
                return
            idx = order[k]
            if idx is None:  # an optional subtask: its effect holds already
                for child in self.base_node(host.steps[k], tuple(sigma.get(t, t) for t in terms[k + 1])):
                    yield from children(k + 1, [*acc, child])
                return
            st = c.steps[idx]
            if st.is_task:
                for child in self.instance(st.name, st.args, st.end, st.start):
                    yield from children(k + 1, [*acc, child])
                return
            name, args = self.trace.actions[st.start]
            action = self.sch.action(name)
            binding = self.sch.bind(action, args)
            if st.start in self.used or not self.sch.holds(action.precondition, binding, self.state):
                return
            here = self._mark()
            adds, dels = self.sch.effects(action.effect, binding, self.state)
            self.state = frozenset((self.state - dels) | adds)
            self.used.add(st.start)
            leaf = -1 - len(self.leaves)  # renumbered once the plan is known
            self.leaves.append(st.start)
            yield from children(k + 1, [*acc, leaf])
            self._restore(here)

        head = tuple(sigma.get(t, t) for t in terms[0])
        for kids in children(0, []):
            self.items[id(host)] = host
            self.decomps[slot] = Decomposition(i, self.tasks.get(key(c.task.name), c.task.name), self._args(head),
                                               self.names[id(host)], tuple(kids))
            yield i
        self._restore(mark)


def explain(
    trace: Trace,
    candidates: Sequence[Candidate],
    hosts: Mapping[int, Learned],
    domain: Domain,
    names: Mapping[str, Learned],
    tasks: hddl.TaskAnnotations,
) -> Explanation:
    """The demonstration's own decomposition over ``domain`` (see the module documentation).

    ``candidates``: the segments extraction found in ``trace``; ``hosts``: for each candidate
    (by ``id``), the merged method that explains it; ``names``: the domain's method names of
    the merged methods."""
    from .pruning import demo_problem

    problem = demo_problem(trace, domain)
    if problem is None:
        return Explanation(trace.name, message="the trace names no goal")
    try:
        gp = hddl.build_goal_problem(domain, problem, tasks=tasks)
    except hddl.GoalProblemError as exc:
        return Explanation(trace.name, message=f"no goal problem: {exc}")
    optional = {key(t.name): t for t in tasks.tasks if t.effect is not None}
    sch = Schemas(domain, trace.objects)
    init = trace_states(trace, sch)[0]
    b = _Builder(trace, candidates, hosts, {id(it): n for n, it in names.items()}, gp.domain, optional, sch, init)
    htn = gp.problem.htn
    network = list(htn.network.subtasks) if htn is not None else []

    def roots_from(r: int, acc: list[int]) -> Iterator[list[int]]:
        if r == len(network):
            yield acc
            return
        sub = network[r]
        args = tuple(key(t.name) for t in sub.args)
        task = optional.get(key(sub.task))
        done = task is not None and holds_literals(_effect_literals(task, args), b.state)
        nodes = b.base_node(sub.task, args) if done else b.instance(sub.task, args, None, None)
        for node in nodes:
            yield from roots_from(r + 1, [*acc, node])

    last = ""
    for n, roots in enumerate(roots_from(0, [])):
        plan = _plan(trace, sch, b, roots)
        report = hddl.verify(gp.domain, gp.problem, plan)
        if report.ok:
            return Explanation(trace.name, plan, True, list(b.items.values()))
        last = f"the decomposition does not verify:\n{report.to_text()}"
        if n + 1 >= _MAX_VERIFIES:
            break
    if last:
        return Explanation(trace.name, None, False, [], last)
    spent = " (the construction's bound was reached)" if b.attempts > _MAX_ATTEMPTS else ""
    return Explanation(trace.name, message=f"no combination of the demonstrated segments explains the "
                       f"initial network{spent}")


def _plan(trace: Trace, sch: Schemas, b: _Builder, roots: Sequence[int]) -> Plan:
    """The plan of the builder's current decomposition: its actions in decomposition order
    (ids after the compound nodes'), and the decomposition lines."""
    leaf_ids = {-1 - n: b.next_id + n for n in range(len(b.leaves))}
    steps = tuple(PlanStep(leaf_ids[-1 - n], *_action(trace, sch, t)) for n, t in enumerate(b.leaves))
    decomps = tuple(
        Decomposition(d.id, d.task, d.args, d.method, tuple(leaf_ids.get(c, c) for c in d.children))
        for d in sorted(b.decomps, key=lambda d: d.id)
    )
    return Plan(steps, tuple(roots), decomps)


def _action(trace: Trace, sch: Schemas, index: int) -> tuple[str, tuple[str, ...]]:
    name, args = trace.actions[index]
    return sch.action(name).name, tuple(args)
