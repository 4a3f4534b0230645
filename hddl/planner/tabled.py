"""Tabled progression for totally ordered models: a compound task is done in one step.

In a total order a task is refined completely before the next one starts, so what a compound
task ``t`` can do from a state ``s`` is a set of end states ``R(t, s)``, the same wherever the
pair occurs.  ``R`` is computed by folding each method's subtasks over sets of states and
tabled (memoised) per pair; recursion through the same pair is a least fixpoint, iterated
until the pair's set stops growing.  Search then needs one node per *position* in the
network: expanding the head ``t`` of ``(t, rest)`` folds all of a method's subtasks but the
last, and the successors are ``(last, rest)`` from each end state.  Keeping the last subtask
in the network keeps tail recursion -- such as the goal wrapper's ``achieve-goals`` -- a search
over states instead of one huge table entry.

Plans are rebuilt afterwards from the tables: for each step, a method and a chain of
intermediate states is found again (a backward search over the folded layers, never using a
(task, state, end) triple twice on one branch, so a fixpoint's cycles cannot loop it).

Two searches use it (:func:`tabled_search`): greedy best-first over concrete nodes, which
finds plans -- on the relaxed plan to the goal where there is a goal, else on unmet goal facts
plus the static estimate of the network; ties to the newest node -- and the same over *codes*
of nodes under object symmetries (:mod:`.symmetry`), which proves unsolvability when no
reachable class admits a renaming of the goal, or, under the renamings that keep the goal,
decides exactly.  Expansion is lazy: one method of the node at a time, those that may add more
of the unmet goal facts first (for the achieve-goals wrapper: root-task instances that may
achieve goal atoms), the node staying on the queue until every method was tried, so a better
child is looked at before the node's other methods are folded.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Generator, Sequence
from dataclasses import field
from typing import TYPE_CHECKING

from .grounding import GroundModel
from .heuristic import closed_over_methods
from .symmetry import Symmetry

if TYPE_CHECKING:
    from dataclasses import dataclass

    from .search import Limits, Op, SearchResult
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Tables", "tabled_search"]

INF = float("inf")
#: table entries kept before the tables are dropped (they are recomputed when needed)
MAX_ENTRIES = 1_500_000
#: nesting of table computations before the search gives up (Python's stack)
MAX_DEPTH = 300
DEEP = f"the tabled search gave up: a task recursion deeper than {MAX_DEPTH} levels"
#: the first time slice of an expansion, in seconds (doubled while it does not fit)
SLICE_TIME = 0.05
#: the same without a deadline, in fold and table calls (about 0.05 s of them)
SLICE_CALLS = 2048
#: method orders (by relevance to the unmet goal facts) kept at a time
ORDER_CACHE = 1024
#: methods tried in one turn of the search before it yields (a finished node ends a turn too)
TURN_METHODS = 32


class GiveUp(Exception):
    """The tables cannot be computed (too deep a recursion)."""


class SliceOver(Exception):
    """The time slice of the current expansion ran out (the portfolio's turn is over)."""


@dataclass(slots=True)
class _Frame:
    """A pair being computed: its depth on the stack, the lowest depth of a pair in progress
    it read (its own when none), the end states so far, and whether a recursive call read
    them during the current pass."""

    depth: int
    low: int
    found: set[int] = field(default_factory=set)
    read: bool = False


class Tables:
    """``R(t, s)``: the end states of refining task ``t`` from state ``s``."""

    def __init__(
        self, model: GroundModel, order: Sequence[Sequence[tuple[int, tuple[int, ...]]]], limits: Limits
    ) -> None:
        self.na = len(model.actions)
        self.actions = model.actions
        self.order = order
        self.limits = limits
        self.memo: dict[tuple[int, int], frozenset[int]] = {}
        self.active: dict[tuple[int, int], _Frame] = {}
        self.depth = 0
        #: calls of fold and run, to read the clock every so often
        self.calls = 0
        #: the time (of ``limits.clock``) at which the current slice ends (:class:`SliceOver`)
        self.slice_end = INF

    def check_clock(self) -> None:
        """The deadline and the slice, read often: one table entry can take long.  Without a
        deadline the slice is counted in calls (``slice_end`` is then a call count)."""
        if self.limits.by_work:
            if self.calls > self.slice_end:
                raise SliceOver
            return
        now = self.limits.clock()
        self.limits.check(now)
        if now > self.slice_end:
            raise SliceOver

    def fold(self, subs: Sequence[int], s: int) -> set[int]:
        """The end states of doing ``subs`` in order from ``s``."""
        states: set[int] = {s}
        na = self.na
        self.calls += 1
        if not self.calls & 0x3F:
            self.check_clock()
        for u in subs:
            if u < na:
                a = self.actions[u]
                nxt = {a.apply(x) for x in states if a.applicable(x)}
            else:
                nxt = set()
                for x in states:
                    nxt |= self.run(u, x)
            if not nxt:
                return nxt
            states = nxt
        return states

    def run(self, t: int, s: int) -> frozenset[int] | set[int]:
        """``R(t, s)`` for a compound task ``t`` (tabled)."""
        k = (t, s)
        self.calls += 1
        if not self.calls & 0x3F:
            self.check_clock()
        got = self.memo.get(k)
        if got is not None:
            return got
        frame = self.active.get(k)
        if frame is not None:
            # recursion through a pair in progress: read its current set, and make every
            # frame above it provisional down to its depth
            for f in self.active.values():
                if f.depth > frame.depth:
                    f.low = min(f.low, frame.depth)
            frame.read = True
            return set(frame.found)
        if self.depth >= MAX_DEPTH:
            raise GiveUp
        self.limits.tick()
        me = _Frame(self.depth, self.depth)
        self.active[k] = me
        self.depth += 1
        found = me.found
        try:
            while True:
                me.read = False
                before = len(found)
                for _, subs in self.order[t - self.na]:
                    found |= self.fold(subs, s)
                # a fixpoint: nobody read the set while it still grew
                if not (me.read and len(found) > before):
                    break
        finally:
            self.depth -= 1
            del self.active[k]
        if me.low < me.depth:  # depends on a pair still in progress: not final
            return found
        if len(self.memo) >= MAX_ENTRIES and not self.active:
            self.memo.clear()
        result = frozenset(found)
        self.memo[k] = result
        return result

    # -- plan reconstruction ----------------------------------------------------------------

    def ends(self, u: int, x: int) -> frozenset[int] | set[int]:
        if u < self.na:
            a = self.actions[u]
            return {a.apply(x)} if a.applicable(x) else set()
        return self.run(u, x)

    def refine(self, t: int, s: int, x: int, path: frozenset[tuple[int, int, int]]) -> list[Op] | None:
        """Ops (as the total-order search writes them) that refine ``t`` from ``s`` to ``x``."""
        if t < self.na:
            return [("a", t)]
        here = (t, s, x)
        if here in path:
            return None
        path = path | {here}
        for mi, subs in self.order[t - self.na]:
            chain = self.chain(subs, s, x, path)
            if chain is not None:
                return [("m", mi), *chain]
        return None

    def chain(
        self, subs: Sequence[int], s: int, x: int, path: frozenset[tuple[int, int, int]]
    ) -> list[Op] | None:
        """Ops doing ``subs`` in order from ``s`` and ending in ``x``, or None."""
        layers: list[set[int]] = [{s}]
        for u in subs:
            nxt: set[int] = set()
            for y in layers[-1]:
                nxt |= self.ends(u, y)
            layers.append(nxt)
        if x not in layers[-1]:
            return None

        def back(i: int, z: int) -> list[Op] | None:
            # the ops for subs[:i] from s, ending in z
            if i == 0:
                return [] if z == s else None
            u = subs[i - 1]
            for y in sorted(layers[i - 1]):
                if z in self.ends(u, y):
                    head = back(i - 1, y)  # noqa: F821 (deleted after the chain)
                    if head is None:
                        continue
                    tail = self.refine(u, y, z, path)
                    if tail is not None:
                        return head + tail
            return None

        try:
            return back(len(subs), x)
        finally:
            del back  # a self-referencing closure: free it without the cyclic GC


def _adds(model: GroundModel) -> list[int]:
    """Per task id, the facts some refinement of it may add (a bitset): for an action its
    add effects (conditional ones included), for a compound task those of every action
    reachable from it in the decomposition graph."""
    return closed_over_methods(model, [a.may_add for a in model.actions])


def _by_relevance(
    methods: Sequence[tuple[int, tuple[int, ...]]], adds: list[int], unmet: int
) -> list[tuple[int, tuple[int, ...]]]:
    """The methods, those whose folded subtasks (all but the last, which stays in the
    network) may add more of the unmet goal facts first; ties keep their order.  Only the
    order changes: every method is still tried."""
    def rel(item: tuple[int, tuple[int, ...]]) -> int:
        r = 0
        for u in item[1][:-1]:
            r |= adds[u]
        return -(r & unmet).bit_count()

    return sorted(methods, key=rel)


# a step of the search: the method at the head, its start state, the state after all its
# subtasks but the last, and the actions settled at the head afterwards
Step = tuple[int, int, int, list["Op"]]


def tabled_search(
    model: GroundModel,
    limits: Limits,
    h: list[float],
    symmetry: Symmetry | None = None,
) -> Generator[None, None, SearchResult]:
    """Greedy best-first search over tabled steps (see the module docstring).

    With ``symmetry`` nodes are merged by code, and methods that a checked renaming fixing
    the node maps from an earlier one are skipped: the result is then SOLVED (a concrete plan
    met on the way), UNSOLVABLE (no reachable class admits a renaming of the goal) or BOUNDED
    (some class does: nothing proven; the search stops there).  With an exact symmetry
    (:attr:`Symmetry.exact`, renamings that keep the goal) it is never BOUNDED for that reason.
    """
    from .search import _TO, Outcome, SearchResult, _start

    rep = _TO(model, h)
    tables = Tables(model, rep.order, limits)
    na = len(model.actions)
    goal_pos, goal_neg = model.goal_pos, model.goal_neg

    from .heuristic import StateAware

    # the relaxed plan to the goal (FF style) guides far better than counting unmet goal
    # facts, but its infinite values (goal out of relaxed reach) prune a node for the goal
    # itself: sound only when every node a code merges has the goal in the same relation,
    # i.e. not under renamings that move the goal
    goal_aware = goal_pos and (symmetry is None or symmetry.exact)
    hs = StateAware(model) if goal_aware else None

    def value(s: int, net: tuple[int, ...]) -> float:
        if hs is not None:
            return hs(s, net) + (goal_neg & s).bit_count()
        return (
            sum(h[t] for t in net)
            + (goal_pos & ~s).bit_count()
            + (goal_neg & s).bit_count()
        )

    start = _start(rep, model)
    if isinstance(start, SearchResult):
        return start
    state, net, init_ops = start

    def node_key(s: int, n: tuple[int, ...]) -> object:
        return (s, n) if symmetry is None else symmetry.code(s, n)

    visited: set[object] = {node_key(state, net)}
    seen: set[tuple[int, tuple[int, ...]]] = {(state, net)}
    parents: list[int] = [-1]
    steps: list[Step | None] = [None]
    states: list[int] = [state]
    nets: list[tuple[int, ...]] = [net]
    counter = itertools.count()
    heap: list[tuple[float, int, int, int]] = [(value(state, net), len(net), next(counter), 0)]

    def plan_ops(i: int, last: Step) -> list[Op] | None:
        """The ops of the path to node ``i`` and then ``last``; None if a step cannot be rebuilt
        (too deep for Python's stack; the other searches then carry on)."""
        chain: list[Step] = [last]
        while i > 0:
            st = steps[i]
            assert st is not None
            chain.append(st)
            i = parents[i]
        out: list[Op] = list(init_ops)
        for mi, s, x, settled in reversed(chain):
            subs = model.methods[mi].subtasks
            try:
                mid = tables.chain(subs[:-1], s, x, frozenset())
            except (RecursionError, GiveUp):
                return None
            if mid is None:  # pragma: no cover - the tables hold x, so a chain exists
                return None
            out += [("m", mi), *mid, *settled]
        return out

    by_work = limits.by_work
    first = SLICE_CALLS if by_work else SLICE_TIME
    budget: float = first
    adds = _adds(model) if goal_pos else None
    # the order methods are tried in, by (head task, unmet goal facts); per node under
    # expansion, the position of the next method to try
    orders: dict[tuple[int, int], list[tuple[int, tuple[int, ...]]]] = {}
    cursor: dict[int, int] = {}
    #: under symmetry, per node under expansion: its methods without renamings of each other
    distinct: dict[int, Sequence[tuple[int, tuple[int, ...]]]] = {}
    turn = 0
    tables.slice_end = INF
    try:
        while heap:
            i = heap[0][3]
            s, n = states[i], nets[i]
            rest = n[1:]
            methods: Sequence[tuple[int, tuple[int, ...]]] = rep.order[n[0] - na]
            if adds is not None and len(methods) > 1:
                # the order depends on the head and the unmet goal facts only: cached by those
                # (bounded), not per node, as many nodes may be half expanded at a time
                okey = (n[0], goal_pos & ~s)
                got = orders.get(okey)
                if got is None:
                    if len(orders) >= ORDER_CACHE:
                        orders.clear()
                    got = orders[okey] = _by_relevance(methods, adds, okey[1])
                methods = got
            if symmetry is not None and len(methods) > 1:
                # methods that a renaming fixing the node maps from earlier ones: skipped
                kept = distinct.get(i)
                if kept is None:
                    if len(distinct) >= ORDER_CACHE:
                        distinct.clear()  # recomputed on demand, deterministically
                    kept = distinct[i] = symmetry.distinct_methods(model, s, n, methods)
                methods = kept
            if not methods:  # a head without refinable methods: a dead end
                heapq.heappop(heap)
                cursor.pop(i, None)
                limits.tick()
                continue
            c = cursor.setdefault(i, 0)
            mi, subs = methods[c]
            # one method at a time (lazy expansion): a node stays at the top of the heap while
            # its methods are tried, and a child better than it is expanded before the rest.
            # A turn (between yields to the portfolio) tries up to TURN_METHODS methods within
            # one slice; a slice that runs out leaves the method to be tried again, and the
            # finished table entries make the next try faster (its time doubles, so it ends)
            if tables.slice_end == INF:
                tables.slice_end = (tables.calls if by_work else limits.clock()) + budget
            try:
                mids = sorted(tables.fold(subs[:-1], s)) if subs else [s]
            except SliceOver:
                budget *= 2
                tables.slice_end = INF
                turn = 0
                yield None
                continue
            budget = first
            turn += 1
            if c + 1 < len(methods):
                cursor[i] = c + 1
            else:
                heapq.heappop(heap)
                del cursor[i]
                distinct.pop(i, None)
                limits.tick()
                turn = TURN_METHODS
            for x in mids:
                settled: list[Op] = []
                r = rep.settle(x, subs[-1:] + rest, settled)
                if r is None:
                    continue
                s2, n2 = r
                limits.generated += 1
                step: Step = (mi, s, x, settled)
                if not n2:
                    if model.goal_holds(s2):
                        tables.slice_end = INF  # rebuilding the plan is not sliced
                        ops = plan_ops(i, step)
                        if ops is None:
                            return SearchResult(Outcome.BOUNDED, note=DEEP)
                        return SearchResult(Outcome.SOLVED, ops)
                    if symmetry is not None and symmetry.goal_orbit(s2):
                        return SearchResult(Outcome.BOUNDED)
                    continue
                if not rep.viable(s2, n2[0]):
                    continue
                if symmetry is not None:
                    # codes cost far more than a set lookup: code each node once
                    if (s2, n2) in seen:
                        continue
                    seen.add((s2, n2))
                k = node_key(s2, n2)
                if k in visited:
                    continue
                visited.add(k)
                v = value(s2, n2)
                if v == INF:
                    continue
                j = len(states)
                states.append(s2)
                nets.append(n2)
                parents.append(i)
                steps.append(step)
                heapq.heappush(heap, (v, len(n2), -next(counter), j))
            if turn >= TURN_METHODS:
                tables.slice_end = INF
                turn = 0
                yield None
    except (GiveUp, RecursionError):
        return SearchResult(Outcome.BOUNDED, note=DEEP)
    return SearchResult(Outcome.UNSOLVABLE)
