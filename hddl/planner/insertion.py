"""Task-insertion HTN planning (TIHTN): the fewest actions to insert besides the hierarchy's.

A TIHTN solution (Geier & Bercher 2011) is a refinement of the initial task network into
primitive tasks, *plus* any primitive tasks inserted anywhere, whose steps are executable from
the initial state and reach the goal.  Progression makes insertion one more kind of successor
(as in the progression-based TIHTN planners of Alford, Bercher & Aha 2015): besides decomposing
a compound task or applying a primitive one of the network, apply *any* applicable action and
keep the network as it is.

The search is a best-first (A*-like) search over (state, network) pairs with 0-1 costs:
decompositions and the network's own actions cost 0, an insertion costs 1.  Nodes are ordered by
f = insertions so far + a lower bound on those still needed -- 1 when the state-aware estimate
proves the node a dead end without insertions (:class:`.heuristic.StateAware`: the network's
actions cannot reach a needed precondition or goal fact in the delete relaxation), else 0, kept
monotone along paths (a dead end's decompositions stay dead ends) -- then by the estimate itself
(greedy within an f value).  Goal nodes are tested when taken from the queue, and a (state,
network) pair is kept with the fewest insertions it was reached with (a cheaper way reopens
it), so the first goal taken has the fewest insertions (optimal).  Insertions are generated
lazily: a node's insertion successors are built only when the queue reaches f = its insertions
+ 1, so a problem solvable without insertions costs no insertion work, and a problem whose
hierarchy is stuck finds one-insertion plans before exploring every stuck node.

Two reductions keep the space small without losing a solution:

* insertion commutes with decomposition (a decomposition does not read the state; method
  preconditions are hidden actions of the network), so nodes whose next step is a decomposition
  get no insertion successors -- actions are inserted only before a primitive task of the
  network, or after the network is done;
* tasks that cannot be refined at all (``min_actions`` infinite) are never introduced;
* a node whose f exceeds ``max_insertions`` is dropped (in particular a dead end that has used
  up all insertions);
* actions whose effects no precondition, effect condition or goal reads are never inserted.

With ``max_insertions=K`` nodes of more than K insertions are never built, so exhausting the
space proves "no solution within K insertions"; without a bound, exhausting it proves the
problem unsolvable even with insertions.  When the clock runs out while the queue is at f = d,
every solution needs at least ``d`` insertions (f never overestimates): the message says so.

Grounding keeps every relaxed-reachable action (:mod:`.augment`): an action reachable only
through an inserted one is a candidate too.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from ..ast import Domain, Plan, Problem
from ..diagnostics import ParseError
from .augment import ROOT, finish_plan, ground_with_all_actions, is_helper_method
from .grounding import GroundModel
from .heuristic import StateAware, min_actions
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
from .search import _PO, STATE_HEURISTIC_LIMIT, Op, _method_order, _PONet

__all__ = ["plan_with_insertion"]

#: added to the estimate of a node that is a dead end unless more actions are inserted
DEAD = 1e9


def plan_with_insertion(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    *,
    timeout: float | None = 60,
    memory_mb: float | None = None,
    max_insertions: int | None = None,
    max_nodes: int | None = None,
    clock: str = "wall",
) -> PlanResult:
    """Solve ``problem`` with the fewest inserted actions (at most ``max_insertions``; ``None``:
    no bound).  The result's ``insertions`` name each inserted action and where it runs; the
    plan's decomposition leaves the inserted steps out (they are reached from no root).
    ``max_nodes`` bounds the expansions (a machine-independent limit: NODE_LIMIT when used up).
    ``clock``: what ``timeout`` counts, ``"wall"`` or ``"cpu"`` (as in :func:`hddl.plan`).

    >>> import hddl
    >>> d = hddl.parse_domain('''(define (domain d) (:predicates (p) (q))
    ...   (:task t) (:method m :parameters () :task (t) :ordered-subtasks (b))
    ...   (:action a :parameters () :precondition () :effect (p))
    ...   (:action b :parameters () :precondition (p) :effect (q)))''')
    >>> p = hddl.parse_problem('(define (problem q) (:domain d) (:htn :subtasks (t)) (:init))')
    >>> r = plan_with_insertion(d, p, max_insertions=2)
    >>> r.status.value, [i.action for i in r.insertions], r.plan.actions
    ('solved', ['(a)'], [('a', ()), ('b', ())])
    """
    t0 = time.monotonic()
    stats = PlanStats(search="insertion")
    if max_insertions is not None and max_insertions < 0:
        return PlanResult(PlanStatus.ERROR, message="max_insertions must be 0 or more", stats=stats)
    try:
        now = clock_named(clock)
    except ValueError as exc:
        return PlanResult(PlanStatus.ERROR, message=str(exc), stats=stats)
    deadline = INF if timeout is None else now() + max(0.0, float(timeout))
    limits = Limits(deadline, memory_mb, clock=now)
    from . import load_within

    try:
        loaded = load_within(domain, problem, limits)
    except (ParseError, OSError) as exc:
        return PlanResult(PlanStatus.ERROR, message=str(exc), stats=stats)
    if isinstance(loaded, str):
        return parsing_stopped(loaded, stats, t0, memory_mb)
    d, p = loaded
    try:
        grounded = ground_with_all_actions(d, p, limits=limits)
    except GROUNDING_FAILURES as exc:
        return grounding_failed(exc, stats, t0, memory_mb)
    model = grounded.model
    t1 = time.monotonic()
    stats.time_ground = t1 - t0
    stats.facts = len(model.facts)
    stats.ground_actions = len(grounded.insertable)
    stats.ground_tasks = sum(1 for t in model.tasks[1:] if not t.name.startswith("__tihtn_"))
    stats.ground_methods = sum(
        1 for m in model.methods if m.task != model.top and not is_helper_method(m.name)
    )
    stats.extra.update(model.stats)
    stats.extra["total_order"] = model.total_order
    stats.extra["max_insertions"] = max_insertions
    search = _Search(model, grounded.insertable, max_insertions, limits, max_nodes)
    stats.extra["relevant_insertable_actions"] = len(search.insertable)
    try:
        outcome = search.run()
    except Stop as stop:
        outcome = stop.outcome
    except MemoryError:
        outcome = "memout"
    t2 = time.monotonic()
    stats.nodes_expanded = limits.expanded
    stats.nodes_generated = limits.generated
    stats.time_search = t2 - t1
    stats.time_total = t2 - t0
    stats.extra["insertions_lower_bound"] = search.layer
    if outcome == "solved":
        assert search.solution is not None
        plan, insertions = _build(model, search.solution)
        stats.extra["plan_length"] = len(plan.steps)
        stats.extra["insertions"] = len(insertions)
        n = len(insertions)
        message = (
            "solved without inserted actions"
            if n == 0
            else f"solved with {n} inserted action{'s' if n != 1 else ''} (the fewest possible)"
        )
        return PlanResult(PlanStatus.SOLVED, plan, message, stats, insertions=insertions)
    if outcome == "unsolvable":
        if search.cut:
            message = (
                f"unsolvable within {max_insertions} inserted action"
                f"{'s' if max_insertions != 1 else ''}: no plan inserts so few"
                " (the search space up to that many insertions was exhausted)"
            )
        elif search.reason:
            message = search.reason
        else:
            message = (
                "unsolvable even with inserted actions (every reachable state and task network "
                "was explored)"
            )
        return PlanResult(PlanStatus.UNSOLVABLE, message=message, stats=stats)
    bound = (
        f"; every plan needs at least {search.layer} inserted action"
        f"{'s' if search.layer != 1 else ''}"
        if search.layer
        else "; the plans without insertions were not all explored yet"
    )
    if outcome == "memout":
        return PlanResult(
            PlanStatus.MEMOUT, message=f"memory limit of {memory_mb} MiB exceeded{bound}", stats=stats
        )
    if search.out_of_nodes:
        return PlanResult(PlanStatus.NODE_LIMIT, stats=stats, message=(
            f"no plan found within the node budget of {max_nodes} expansions{bound}"))
    cpu = " of CPU time" if clock == "cpu" else ""
    return PlanResult(PlanStatus.TIMEOUT, message=f"no plan found within {timeout:g} s{cpu}{bound}",
                      stats=stats)


def _po_key(net: _PONet) -> object:
    """The network up to renaming occurrences, as :meth:`_PONet.canonical` but cheaper:
    predecessor signatures and ranks as frozensets (no sorting inside).  Equal keys still spell
    out the same graph (every occurrence's task and its predecessors' ranks), so equal keys mean
    isomorphic networks; isomorphic networks with tied signatures may get different keys."""
    tasks, preds = net.tasks, net.preds
    sig: dict[int, int] = {}
    # a predecessor has strictly fewer predecessors (the sets are transitively closed)
    for o in sorted(tasks, key=lambda o: len(preds[o])):
        ps = preds[o]
        sig[o] = hash((tasks[o], frozenset([sig[q] for q in ps]), len(ps))) if ps else hash(tasks[o])
    order = sorted(tasks, key=lambda o: (sig[o], tasks[o]))
    rank = {o: r for r, o in enumerate(order)}
    return tuple((tasks[o], frozenset([rank[q] for q in preds[o]])) for o in order)


def _literal_bits(f: object, out: set[int]) -> None:
    """The fact bits a ground formula tree mentions."""
    if isinstance(f, tuple):
        if f[0] == "lit":
            out.add(f[1])
        else:
            for part in f[1]:
                _literal_bits(part, out)


def _relevant(model: GroundModel) -> Callable[[int], bool]:
    """Whether inserting an action can ever matter: it adds a fact some precondition, effect
    condition or the goal needs true, or deletes one needed false.  An action that does neither
    changes nothing any later check reads, so a plan inserting it also works without it (with
    one insertion fewer): leaving it out loses no optimal plan."""
    pos, neg = model.goal_pos, model.goal_neg
    both: set[int] = set()
    for f in model.goal_extra:
        _literal_bits(f, both)
    for a in model.actions:
        pos |= a.pre_pos
        neg |= a.pre_neg
        for f in a.pre_extra:
            _literal_bits(f, both)
        for cpos, cneg, extra, _, _ in a.cond:
            pos |= cpos
            neg |= cneg
            for f in extra:
                _literal_bits(f, both)
    for bit in both:
        pos |= 1 << bit
        neg |= 1 << bit
    acts = model.actions

    def useful(i: int) -> bool:
        a = acts[i]
        if a.add & pos or a.delete & neg:
            return True
        return any(cadd & pos or cdel & neg for _, _, _, cadd, cdel in a.cond)

    return useful


class _Search:
    """Best-first search over (state, network) with insertions as cost; see the module
    docstring."""

    def __init__(
        self,
        model: GroundModel,
        insertable: tuple[int, ...],
        k: int | None,
        limits: Limits,
        max_nodes: int | None = None,
    ) -> None:
        self.model = model
        self.na = len(model.actions)
        self.k = k
        self.limits = limits
        self.max_nodes = max_nodes
        self.out_of_nodes = False
        self.h = min_actions(model)
        self.total = model.total_order
        self.order = _method_order(model, self.h)
        self.po = None if self.total else _PO(model, self.h)
        small = len(model.methods) + len(model.actions) <= STATE_HEURISTIC_LIMIT
        self.hs = StateAware(model) if small else None
        acts = model.actions
        useful = _relevant(model)
        self.insertable = [(acts[a].pre_pos, acts[a].pre_neg, a) for a in insertable if useful(a)]
        #: the f value being expanded: every plan needs at least this many insertions
        self.layer = 0
        #: True when a node was not built because it needed more than ``k`` insertions
        self.cut = False
        self.reason = ""
        self.solution: list[Op] | None = None
        self.states: list[int] = []
        self.nets: list[object] = []
        self.parents: list[int] = []
        self.ops: list[list[Op]] = []
        self.costs: list[int] = []
        self.keys: list[object] = []
        #: the fewest insertions each (state, network key) was reached with
        self.best: dict[tuple[int, object], int] = {}
        #: per node: a dead end unless more actions are inserted (pathmax-propagated)
        self.dead: list[bool] = []

    # -- network representation --------------------------------------------------------

    def _key(self, net: object) -> object:
        if self.total:
            return net
        assert isinstance(net, _PONet)
        return _po_key(net)

    def _size(self, net: object) -> int:
        return len(net) if self.total else len(net.tasks)  # type: ignore[arg-type, attr-defined]

    def _children(self, state: int, net: object) -> tuple[Iterator[tuple[int, object, list[Op]]], bool]:
        """The cost-0 successors, and whether the node may get insertion successors."""
        na = self.na
        if self.total:
            assert isinstance(net, tuple)
            if not net:
                return iter(()), True
            head = net[0]
            if head >= na:
                return self._decompose(state, net), False
            return self._apply(state, net), True
        assert isinstance(net, _PONet) and self.po is not None
        compound = any(not p and net.tasks[o] >= na for o, p in net.preds.items())
        return self.po.successors(state, net), not compound  # type: ignore[return-value]

    def _decompose(self, state: int, net: tuple[int, ...]) -> Iterator[tuple[int, object, list[Op]]]:
        rest = net[1:]
        methods = self.model.methods
        for mi in self.order[net[0] - self.na]:
            yield state, methods[mi].subtasks + rest, [("m", mi)]

    def _apply(self, state: int, net: tuple[int, ...]) -> Iterator[tuple[int, object, list[Op]]]:
        a = self.model.actions[net[0]]
        if a.applicable(state):
            yield a.apply(state), net[1:], [("a", net[0])]

    # -- driver ------------------------------------------------------------------------

    def _add(
        self, state: int, net: object, parent: int, ops: list[Op], cost: int, nk: object
    ) -> int:
        """Store a node reached with ``cost`` insertions; -1 if it was reached as cheaply
        before.  ``nk``: the network's key."""
        self.limits.generated += 1
        k = (state, nk)
        old = self.best.get(k)
        if old is not None and old <= cost:
            return -1
        self.best[k] = cost
        i = len(self.states)
        self.keys.append(nk)
        self.states.append(state)
        self.nets.append(net)
        self.parents.append(parent)
        self.ops.append(ops)
        self.costs.append(cost)
        return i

    def _path(self, i: int) -> list[Op]:
        out: list[list[Op]] = []
        while i >= 0:
            out.append(self.ops[i])
            i = self.parents[i]
        return [op for step in reversed(out) for op in step]

    def _value(self, state: int, net: object) -> float:
        """Order within a layer: the state-aware estimate (greedy best-first); a node that is
        a dead end without further insertions goes last but is kept (insertions may rescue
        it)."""
        tasks = net if self.total else list(net.tasks.values())  # type: ignore[attr-defined]
        static = sum(self.h[t] for t in tasks)  # type: ignore[attr-defined]
        if self.hs is None:
            return static
        v = self.hs(state, tasks)  # type: ignore[arg-type]
        return v if v < INF else DEAD + static

    def run(self) -> str:
        model = self.model
        if not model.goal_possible:
            self.reason = "unsolvable even with inserted actions: a static fact of the goal is false"
            return "unsolvable"
        if self.h[model.top] == INF:
            self.reason = (
                "unsolvable even with inserted actions: the initial task network has no "
                "refinement into actions that can ever become applicable, so inserting actions "
                "cannot help"
            )
            return "unsolvable"
        start: object = (model.top,) if self.total else _PONet({0: model.top}, {0: frozenset()})
        root = self._add(model.init, start, -1, [], 0, self._key(start))
        # entries: (f, estimate, size, tie, node, inserting).  f = insertions so far + a lower
        # bound on those still needed (1 for a dead end without insertions, else 0), kept
        # monotone along paths (pathmax); inserting=True stands for the node's insertion
        # successors.  Goal nodes are tested when popped, so the first one has the fewest.
        counter = itertools.count()
        v0 = self._value(model.init, start)
        self.dead = [v0 >= DEAD]
        todo: list[tuple[int, float, int, int, int, bool]] = [(int(v0 >= DEAD), v0, 1, 0, root, False)]
        limits = self.limits
        while todo:
            f, value, _, _, i, inserting = heapq.heappop(todo)
            state, net, cost = self.states[i], self.nets[i], self.costs[i]
            if self.best[(state, self.keys[i])] < cost:
                continue  # reached more cheaply since
            limits.tick()
            if self.max_nodes is not None and limits.expanded > self.max_nodes:
                self.out_of_nodes = True
                return "timeout"
            if limits.expanded & 0xF == 0:  # expansions of large networks are slow
                limits.check()
            self.layer = f
            if not inserting and not self._size(net) and model.goal_holds(state):
                self.solution = self._path(i)
                return "solved"
            if inserting:
                g = cost + 1
                children: Iterator[tuple[int, object, list[Op]]] = self._insertions(state, net)
                may_insert, inherit, same = False, False, self.keys[i]
            else:
                g = cost
                children, may_insert = self._children(state, net)
                # pathmax: a dead end stays one without insertions whatever is decomposed
                inherit, same = self.dead[i], None
            for s2, n2, ops in children:
                nk = same if same is not None else self._key(n2)
                old = self.best.get((s2, nk))
                if old is not None and old <= g:
                    continue
                goal = not self._size(n2) and model.goal_holds(s2)
                v = -1.0 if goal else self._value(s2, n2)
                dead = not goal and (inherit or v >= DEAD)
                f2 = g + (1 if dead else 0)
                if self.k is not None and f2 > self.k:
                    self.cut = True
                    continue
                j = self._add(s2, n2, i, ops, g, nk)
                if j < 0:
                    continue
                self.dead.append(dead)
                heapq.heappush(todo, (f2, v, self._size(n2), -next(counter), j, False))
            if may_insert and self.insertable:
                if self.k is not None and cost + 1 > self.k:
                    self.cut = True
                else:
                    heapq.heappush(todo, (cost + 1, value, self._size(net), -next(counter), i, True))
        return "unsolvable"

    def _insertions(self, state: int, net: object) -> Iterator[tuple[int, object, list[Op]]]:
        actions = self.model.actions
        for pos, neg, a in self.insertable:
            if state & pos != pos or state & neg:
                continue
            act = actions[a]
            if act.pre_extra and not act.applicable(state):
                continue
            yield act.apply(state), net, [("i", a)]


def _build(model: GroundModel, ops: list[Op]) -> tuple[Plan, tuple[Insertion, ...]]:
    from . import build_plan

    hops: list[Op] = []
    after: list[int] = []
    inserted: list[tuple[str, tuple[str, ...]]] = []
    count = 0
    for op in ops:
        if op[0] == "i":
            a = model.actions[op[1]]
            after.append(count)
            inserted.append((a.name, a.args))
            continue
        hops.append(op)
        if op[0] == "a":
            ai = op[-1]
            assert isinstance(ai, int)
            if not model.actions[ai].hidden:
                count += 1
    built = build_plan(model, hops, model.total_order)
    plan, positions = finish_plan(built, after, inserted, (ROOT,))
    insertions = tuple(
        Insertion(pos, name, args, aft)
        for pos, (name, args), aft in zip(positions, inserted, after, strict=True)
    )
    return plan, insertions
