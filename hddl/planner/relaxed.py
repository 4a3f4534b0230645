"""The relaxed-composition heuristic: FF over a classical model that includes the hierarchy.

Höller, Bercher, Behnke and Biundo's relaxed composition (RC, AAAI 2018; "rc2" in PANDA's
progression search) turns the HTN problem into a classical one whose delete relaxation sees the
hierarchy: besides the state facts there is one fact ``reached(t)`` per task; an action keeps its
preconditions and effects and adds ``reached(a)``; a method becomes an operator whose
preconditions are ``reached(s)`` for each of its subtasks and whose effect is
``reached(task)``.  A search node (state, network) then asks for ``reached(t)`` for every task
of the network, and the problem's ``:goal`` facts, from the node's state with no ``reached``
fact true.  A relaxed plan for that (FF style: best supporters by the additive cost, chained
back from the goals) counts the actions *and* the decompositions the network still needs, with
the state deciding which methods can work: a method whose actions need facts nobody can produce
in the relaxation is never a supporter.

The exploration uses only the operators of the network's own refinements (a real refinement
uses no others), which also makes it see dead ends; it is cached per (state, operators), and the
network enters otherwise only as the goal, so a node whose exploration is cached costs one
backward chaining.  It stops once the node's goal facts are settled and resumes where it
stopped for a later node with the same key: the values are those of the full exploration.  On big models (over :attr:`RelaxedComposition.RESTRICT` operators) it uses
all operators, once per state: decompositions keep the state, so most nodes then cost a backward
chaining.  Infinity is sound: a real refinement of the network is a relaxed plan (actions in any
order, methods bottom-up), so a node with an unreachable goal fact has none.  A task occurring
several times is asked for once; each further occurrence adds its least number of actions
(:func:`.heuristic.min_actions`).  The value is an estimate, not a bound (it may overestimate),
as in PANDA.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .grounding import GroundModel
from .heuristic import closed_over_methods, min_actions

__all__ = ["RelaxedComposition"]

if TYPE_CHECKING:  # numpy is imported only for big models: hddl plan starts without it
    import numpy as np
    import numpy.typing as npt

INF = float("inf")


def _bits(x: int) -> list[int]:
    """The positions of the set bits of ``x``, ascending (linear in its length: the
    ``x & -x`` loop is quadratic on the bitsets of big models)."""
    s = bin(x)[:1:-1]
    out: list[int] = []
    i = s.find("1")
    while i >= 0:
        out.append(i)
        i = s.find("1", i + 1)
    return out


@dataclass(slots=True)
class _Exploration:
    """A (possibly unfinished) exploration: the operators it may use, per fact its additive
    cost and best supporter so far, per operator its unmet preconditions and their summed
    cost, the queue of facts to settle and the settled ones."""

    allowed: bytearray
    mask: npt.NDArray[np.bool_] | None
    cost: list[float]
    sup: list[int]
    unmet: list[int]
    acc: list[float]
    heap: list[tuple[float, int]]
    done: bytearray


class RelaxedComposition:
    """FF's relaxed-plan size in the relaxed composition of ``model`` (see the module).

    ``model``'s operators are its actions (cost 1, hidden method-precondition actions 0) and its
    methods (cost ``method_cost``).  ``h(state, tasks)`` is the cost of the relaxed plan for
    ``reached(t)`` of every task in ``tasks`` plus the goal facts; ``inf`` when one of them is
    unreachable.

    >>> import hddl
    >>> from hddl.planner.grounding import ground
    >>> d = hddl.parse_domain('''(define (domain d) (:predicates (p) (q))
    ...   (:task t) (:method m :task (t) :ordered-subtasks (and (a) (b)))
    ...   (:action a :effect (p)) (:action b :precondition (p) :effect (q)))''')
    >>> p = hddl.parse_problem('''(define (problem x) (:domain d)
    ...   (:htn :ordered-subtasks (t)) (:init))''')
    >>> model = ground(d, p)
    >>> h = RelaxedComposition(model)
    >>> h(model.init, [model.top])      # a, b, the method m and the initial network's method
    4.0
    """

    #: explorations kept (one per state and set of operators)
    CACHE = 4096
    #: on models with more operators (actions plus methods) the exploration uses all of them,
    #: once per state, instead of only those of the network's refinements, once per state and
    #: network: weaker, but on a big model a node costs a backward chaining instead of an
    #: exploration (decompositions keep the state)
    RESTRICT = 20_000
    #: list slots (costs, supporters, counters) the kept explorations may hold together
    ROOM = 20_000_000
    #: facts with more consumers have them filtered by numpy in restricted explorations
    WIDE = 64
    #: models with at least this many operators use numpy for operator masks and wide facts;
    #: smaller ones (every problem of the IPC sample) never import it (0.05-0.1 s a process)
    NUMPY_FROM = 5_000

    def __init__(self, model: GroundModel, method_cost: float = 1.0) -> None:
        nf = len(model.facts)
        na = len(model.actions)
        self.nf = nf
        self.ntasks = na + len(model.tasks)
        nfacts = nf + self.ntasks
        pres: list[list[int]] = []
        adds: list[list[int]] = []
        costs: list[float] = []
        for i, a in enumerate(model.actions):
            pres.append(_bits(a.pre_pos))
            adds.append([*_bits(a.may_add), nf + i])
            costs.append(0.0 if a.hidden else 1.0)
        for m in model.methods:
            pres.append(sorted({nf + s for s in m.subtasks}))
            adds.append([nf + m.task])
            costs.append(method_cost)
        self.pres = pres
        self.adds = adds
        self.costs = costs
        self.npre = [len(p) for p in pres]
        consumers: list[list[int]] = [[] for _ in range(nfacts)]
        for o, p in enumerate(pres):
            for f in p:
                consumers[f].append(o)
        self.consumers = consumers
        self.free = [o for o, p in enumerate(pres) if not p]
        self.goal = _bits(model.goal_pos)
        self.least = min_actions(model)
        # per task, the operators (actions, then methods) of its refinements, as a bitset
        self.restrict = len(pres) <= self.RESTRICT
        actions = [1 << i for i in range(na)]
        self.reach = (
            closed_over_methods(model, actions, [1 << (na + mi) for mi in range(len(model.methods))])
            if self.restrict else actions + [0] * len(model.tasks)
        )
        self._everything = bytearray(b"\x01") * len(pres)
        self._allowed: dict[int, tuple[bytearray, npt.NDArray[np.bool_] | None]] = {}
        self._room_masks = max(16, min(self.CACHE, self.ROOM // (len(pres) + 1)))
        self._np: Any = None
        self.wide: dict[int, npt.NDArray[np.intp]] = {}
        if len(pres) >= self.NUMPY_FROM:
            import numpy

            self._np = numpy
            self.wide = {f: numpy.array(c, dtype=numpy.intp)
                         for f, c in enumerate(consumers) if len(c) > self.WIDE}
        self._cache: dict[tuple[int, int], _Exploration] = {}
        # explorations kept: CACHE, fewer on big models (each holds a few lists as long as
        # the facts plus the operators)
        self._room = max(16, min(self.CACHE, self.ROOM // (nfacts + len(pres))))

    def _allow(self, r: int) -> tuple[bytearray, npt.NDArray[np.bool_] | None]:
        """The operators of the bitset ``r`` as a 0/1 byte per operator, and as a numpy mask
        (numpy unpacks the bitset at C speed: a Python loop over its bits cost more than the
        exploration on models with 100,000 operators)."""
        got = self._allowed.get(r)
        if got is None:
            n = len(self.pres)
            np_ = self._np
            if np_ is None:  # a small model: no mask, no wide facts (see NUMPY_FROM)
                plain = bytearray(n)
                for o in _bits(r):
                    plain[o] = 1
                got = (plain, None)
            else:
                raw = np_.frombuffer(r.to_bytes((n + 7) // 8, "little"), dtype=np_.uint8)
                bits = np_.unpackbits(raw, count=n, bitorder="little")
                got = (bytearray(bits.tobytes()), bits.view(np_.bool_))
            if len(self._allowed) >= self._room_masks:
                self._allowed.clear()
            self._allowed[r] = got
        return got

    def _start(self, state: int, r: int) -> _Exploration:
        """A new exploration from ``state`` over the operators of ``r`` (-1: all), before its
        first fact is settled."""
        if r >= 0:
            allowed, mask = self._allow(r)
        else:
            allowed, mask = self._everything, None
        nfacts = self.nf + self.ntasks
        cost = [INF] * nfacts
        sup = [-1] * nfacts
        heap: list[tuple[float, int]] = []
        for f in _bits(state):
            cost[f] = 0.0
            heap.append((0.0, f))
        adds, costs = self.adds, self.costs
        for o in self.free:
            if not allowed[o]:
                continue
            v = costs[o]
            for g in adds[o]:
                if v < cost[g]:
                    cost[g] = v
                    sup[g] = o
                    heap.append((v, g))
        heapq.heapify(heap)
        return _Exploration(
            allowed,
            mask,
            cost,
            sup,
            list(self.npre),
            [0.0] * len(self.npre),
            heap,
            bytearray(nfacts),
        )

    def explore(
        self, state: int, r: int = -1, targets: Sequence[int] | None = None
    ) -> tuple[list[float], list[int]]:
        """Per fact (state facts, then ``reached`` facts by task id): its additive cost from
        ``state`` using the operators in the bitset ``r`` (-1: all), and its best supporter
        (-1: true in ``state`` or unreachable).

        With ``targets`` (fact ids) the exploration stops as soon as all of them are settled
        (or unreachable): their costs and supporters, and those of every fact a backward
        chaining from them meets, are then final (an operator fires only once its
        preconditions are settled, and costs are not negative), the others may not be.  It is
        kept and resumed by a later call with the same state and operators, so the values
        are those of the full exploration."""
        key = (state, r)
        ex = self._cache.get(key)
        if ex is None:
            ex = self._start(state, r)
            if len(self._cache) >= self._room:
                self._cache.clear()
            self._cache[key] = ex
        cost, sup, heap, done = ex.cost, ex.sup, ex.heap, ex.done
        if not heap:
            return cost, sup
        want: set[int] | None = None
        if targets is not None:
            want = {f for f in targets if not done[f]}
            if not want:
                return cost, sup
        allowed, unmet, acc = ex.allowed, ex.unmet, ex.acc
        adds, costs, consumers = self.adds, self.costs, self.consumers
        # a fact with many consumers (a state fact most actions need) has them filtered by
        # numpy: on big models most of them lie outside a network's refinements
        mask = ex.mask
        wide = self.wide if mask is not None else {}  # no mask: unrestricted, or a small model
        pop, push = heapq.heappop, heapq.heappush
        while heap:
            c, f = pop(heap)
            if done[f]:
                continue
            done[f] = 1
            w = wide.get(f)
            for o in consumers[f] if w is None else w[mask[w]].tolist():  # type: ignore[index]  # wide only with a mask
                if not allowed[o]:
                    continue
                acc[o] += c
                unmet[o] -= 1
                if not unmet[o]:
                    v = acc[o] + costs[o]
                    for g in adds[o]:
                        if v < cost[g]:
                            cost[g] = v
                            sup[g] = o
                            push(heap, (v, g))
            if want is not None and f in want:
                want.discard(f)
                if not want:
                    break
        return cost, sup

    def __call__(self, state: int, tasks: Sequence[int]) -> float:
        distinct = set(tasks)
        r = -1
        if self.restrict:
            reach = self.reach
            r = 0
            for t in distinct:
                r |= reach[t]
        nf = self.nf
        open_facts = [nf + t for t in distinct]
        open_facts.extend(self.goal)
        cost, sup = self.explore(state, r, open_facts)
        # the relaxation asks for reached(t) once however often t occurs; each further
        # occurrence needs a refinement of its own, at least min_actions(t) actions
        total = 0.0
        if len(distinct) < len(tasks):
            least = self.least
            for t in tasks:
                total += least[t]
            for t in distinct:
                total -= least[t]
        used: set[int] = set()
        seen: set[int] = set()
        pres, costs = self.pres, self.costs
        while open_facts:
            f = open_facts.pop()
            if f in seen:
                continue
            seen.add(f)
            if cost[f] == INF:
                return INF
            o = sup[f]
            if o < 0 or o in used:
                continue
            used.add(o)
            total += costs[o]
            open_facts.extend(pres[o])
        return total


class OrderedReachability:
    """A dead-end test for partially ordered networks that respects their ordering.

    The relaxed progression of a network: from the node's state, a primitive occurrence whose
    predecessors are all gone is removed when its (positive) preconditions hold in the relaxed
    state, adding its effects; a compound one whose predecessors are gone is removed at once and
    every action of its refinements joins the pool whose delete-relaxed closure extends the
    relaxed state.  A primitive one also stays blocked while it needs false a fact that holds in
    the node's state and that neither a removed action nor one of the pool may delete.  If
    occurrences remain when nothing changes, no order of execution can run them: a real
    execution only ever runs an action of an occurrence whose predecessors have all finished,
    from a state the relaxed one includes and after deletes only of actions that could run
    before it, so it would remove them too.  Unlike the
    unordered relaxations (:class:`RelaxedComposition`, :class:`.heuristic.StateAware`) this
    sees a method precondition that only tasks ordered after it could make true.
    """

    CACHE = 20_000

    def __init__(self, model: GroundModel) -> None:
        na = len(model.actions)
        self.na = na
        self.pre = [a.pre_pos for a in model.actions]
        self.add = [a.may_add for a in model.actions]
        self.neg = [a.pre_neg for a in model.actions]
        # per task: the actions of its refinements (a bitset over actions) and every fact one
        # of them may delete
        self.acts = closed_over_methods(model, [1 << i for i in range(na)])
        self.dels = closed_over_methods(model, [a.may_delete for a in model.actions])
        self._closure: dict[tuple[int, int], int] = {}

    def _close(self, facts: int, pool: int) -> int:
        key = (facts, pool)
        got = self._closure.get(key)
        if got is not None:
            return got
        pre, add = self.pre, self.add
        pending = _bits(pool)
        reached = facts
        grow = True
        while grow:
            grow = False
            rest: list[int] = []
            for i in pending:
                if reached & pre[i] == pre[i]:
                    if add[i] & ~reached:
                        reached |= add[i]
                        grow = True
                else:
                    rest.append(i)
            pending = rest
        if len(self._closure) >= self.CACHE:
            self._closure.clear()
        self._closure[key] = reached
        return reached

    def dead(self, state: int, tasks: dict[int, int], preds: dict[int, frozenset[int]]) -> bool:
        """True when the network (occurrence -> task, occurrence -> its predecessors,
        transitively closed) cannot be progressed to the end from ``state``."""
        na = self.na
        pre, add, acts = self.pre, self.add, self.acts
        left = {o: len(p) for o, p in preds.items()}
        succs: dict[int, list[int]] = {}
        for o, p in preds.items():
            for q in p:
                succs.setdefault(q, []).append(o)
        ready = [o for o, n in left.items() if not n]
        facts = state
        pool = 0
        # facts that something able to run may delete: a fact true in the state and outside
        # this stays true, so an action that needs it false never runs
        deletable = 0
        removed = 0
        blocked: list[int] = []
        neg, dels = self.neg, self.dels
        while True:
            progress = False
            for o in ready:
                t = tasks[o]
                if t >= na:
                    pool |= acts[t]
                    deletable |= dels[t]
                elif facts & pre[t] == pre[t] and not neg[t] & state & ~deletable:
                    facts |= add[t]
                    deletable |= dels[t]
                else:
                    blocked.append(o)
                    continue
                progress = True
                removed += 1
                for s in succs.get(o, ()):
                    left[s] -= 1
                    if not left[s]:
                        blocked.append(s)
            if pool:
                grown = self._close(facts, pool)
                if grown != facts:
                    facts = grown
                    progress = True
            if not progress:
                return removed < len(tasks)
            ready, blocked = blocked, []
