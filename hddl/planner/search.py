"""Progression search over ground task networks.

Two network representations share one search driver:

* total order (every method and the initial network totally ordered): the network is a tuple of
  task ids, the head is progressed (an action is applied, a compound task replaced by a method's
  subtasks); actions that end up at the head after a decomposition are applied at once (there is
  no choice in a total order), so only networks with a compound head or empty are stored;
* partial order: the network maps occurrence ids to task ids and predecessor sets (kept
  transitively closed); if a compound task has no predecessor, one such task (the oldest) is
  decomposed, otherwise every applicable unconstrained action is a successor.  Decomposition
  commutes with progression, and method preconditions are hidden leading actions, so this loses
  no plan.

Loop detection: every generated (state, network) pair is stored in a visited set; partial-order
networks are keyed by a canonical labelling (occurrences sorted by a structural hash, edges
listed under that order), so the same network reached by different interleavings is found.

Search: depth-first (successors in increasing heuristic order, ties in method order) with a bound
on the network length, then greedy best-first search when DFS hit the bound or used its share of
the time.  Exhausting the space without hitting any bound proves the problem unsolvable.
"""

from __future__ import annotations

import heapq
import itertools
import resource
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Union

from ..ground import GroundModel
from .heuristic import StateAware, min_actions

__all__ = ["Limits", "Outcome", "SearchResult", "search"]

INF = float("inf")
#: models up to this many methods plus actions get the state-aware heuristic in best-first search
STATE_HEURISTIC_LIMIT = 4000
#: in "auto", DFS gets at most this many expansions and this share of the time before GBFS
DFS_BUDGET = 5000
DFS_TIME_SHARE = 0.25


class Outcome:
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    MEMOUT = "memout"
    #: the search stopped at a bound (DFS network length): nothing proven
    BOUNDED = "bounded"


class _Stop(Exception):
    def __init__(self, outcome: str) -> None:
        self.outcome = outcome


@dataclass(slots=True)
class Limits:
    """Deadline (``time.monotonic()``) and an optional peak-memory limit in MiB."""

    deadline: float
    memory_mb: float | None = None
    expanded: int = 0
    generated: int = 0

    def tick(self) -> None:
        self.expanded += 1
        if self.expanded & 0xFF == 0:
            if time.monotonic() > self.deadline:
                raise _Stop(Outcome.TIMEOUT)
            if self.memory_mb is not None and self.expanded & 0xFFF == 0:
                # ru_maxrss is KiB on Linux
                rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
                if rss > self.memory_mb:
                    raise _Stop(Outcome.MEMOUT)


# operations along a solution path
#   total order: ("m", method) and ("a", action) applied at the head
#   partial order: ("m", occ, method, child occs) and ("a", occ, action)
Op = Union[tuple[str, int], tuple[str, int, int], tuple[str, int, int, tuple[int, ...]]]


@dataclass(slots=True)
class SearchResult:
    outcome: str
    ops: list[Op] = field(default_factory=list)
    total_order: bool = True
    search: str = ""


# --------------------------------------------------------------------------------------------
# total order


class _TO:
    """Successor generation for totally ordered networks (tuples of task ids)."""

    def __init__(self, model: GroundModel, h: list[float]) -> None:
        self.model = model
        self.na = len(model.actions)
        self.h = h
        na = self.na
        # methods of each compound task, cheapest refinement first (ties: method order)
        self.order: list[list[tuple[int, tuple[int, ...], float]]] = []
        for t in model.tasks:
            ms = []
            for mi in t.methods:
                subs = model.methods[mi].subtasks
                cost = sum(h[s] for s in subs)
                if cost < INF:
                    ms.append((mi, subs, cost))
            ms.sort(key=lambda x: x[2])
            self.order.append(ms)
        self.actions = model.actions
        del na

    def settle(
        self, state: int, net: tuple[int, ...], ops: list[Op]
    ) -> tuple[int, tuple[int, ...]] | None:
        """Apply the actions at the head; None when one is inapplicable."""
        na = self.na
        i = 0
        n = len(net)
        actions = self.actions
        while i < n and net[i] < na:
            a = actions[net[i]]
            if state & a.pre_pos != a.pre_pos or state & a.pre_neg:
                return None
            if a.pre_extra and not a.applicable(state):
                return None
            state = a.apply(state)
            ops.append(("a", net[i]))
            i += 1
        return state, net[i:] if i else net

    def successors(
        self, state: int, net: tuple[int, ...]
    ) -> Iterator[tuple[int, tuple[int, ...], list[Op], float]]:
        head = net[0]
        rest = net[1:]
        hrest = sum(self.h[t] for t in rest) if len(rest) < 64 else 0.0
        for mi, subs, cost in self.order[head - self.na]:
            ops: list[Op] = [("m", mi)]
            r = self.settle(state, subs + rest, ops)
            if r is None:
                continue
            yield r[0], r[1], ops, cost + hrest


# --------------------------------------------------------------------------------------------
# partial order


@dataclass(slots=True, frozen=True)
class _PONet:
    """occurrence -> task, occurrence -> predecessors (transitively closed)."""

    tasks: dict[int, int]
    preds: dict[int, frozenset[int]]

    def canonical(self) -> tuple[tuple[int, tuple[int, ...]], ...]:
        occs = sorted(self.tasks, key=lambda o: len(self.preds[o]))
        sig: dict[int, int] = {}
        for o in occs:  # predecessors have strictly fewer predecessors
            sig[o] = hash((self.tasks[o], tuple(sorted(sig[p] for p in self.preds[o]))))
        order = sorted(self.tasks, key=lambda o: (sig[o], self.tasks[o]))
        rank = {o: i for i, o in enumerate(order)}
        return tuple(
            (self.tasks[o], tuple(sorted(rank[p] for p in self.preds[o]))) for o in order
        )


class _PO:
    def __init__(self, model: GroundModel, h: list[float]) -> None:
        self.model = model
        self.na = len(model.actions)
        self.h = h
        self.counter = itertools.count(1)
        self.order: list[list[int]] = []
        for t in model.tasks:
            ms = [
                mi
                for mi in t.methods
                if sum(h[s] for s in model.methods[mi].subtasks) < INF
            ]
            ms.sort(key=lambda mi: sum(h[s] for s in model.methods[mi].subtasks))
            self.order.append(ms)

    def initial(self) -> _PONet:
        return _PONet({0: self.model.top}, {0: frozenset()})

    def successors(
        self, state: int, net: _PONet
    ) -> Iterator[tuple[int, _PONet, list[Op], float]]:
        na = self.na
        frontier = sorted(o for o, p in net.preds.items() if not p)
        compound = [o for o in frontier if net.tasks[o] >= na]
        h = self.h
        if compound:
            occ = compound[0]
            task = net.tasks[occ]
            base = sum(h[t] for o, t in net.tasks.items() if o != occ)
            for mi in self.order[task - na]:
                m = self.model.methods[mi]
                kids = tuple(next(self.counter) for _ in m.subtasks)
                tasks = dict(net.tasks)
                del tasks[occ]
                preds: dict[int, frozenset[int]] = {}
                kidset = frozenset(kids)
                outer = net.preds[occ]
                for o, p in net.preds.items():
                    if o == occ:
                        continue
                    preds[o] = (p - {occ}) | kidset if occ in p else p
                for i, (k, s) in enumerate(zip(kids, m.subtasks)):
                    tasks[k] = s
                    if m.preds is None:
                        preds[k] = outer | frozenset(kids[:i])
                    else:
                        preds[k] = outer | frozenset(kids[j] for j in m.preds[i])
                cost = base + sum(h[s] for s in m.subtasks)
                yield state, _PONet(tasks, preds), [("m", occ, mi, kids)], cost
            return
        hsum = sum(h[t] for t in net.tasks.values())
        for occ in frontier:
            a = self.model.actions[net.tasks[occ]]
            if not a.applicable(state):
                continue
            tasks = dict(net.tasks)
            del tasks[occ]
            preds = {o: (p - {occ} if occ in p else p) for o, p in net.preds.items() if o != occ}
            yield a.apply(state), _PONet(tasks, preds), [("a", occ, net.tasks[occ])], hsum - h[
                net.tasks[occ]
            ]


# --------------------------------------------------------------------------------------------
# drivers


def _dfs_to(
    gen: _TO, model: GroundModel, limits: Limits, bound: int, stop_at: float, budget: int = -1
) -> SearchResult:
    init_ops: list[Op] = []
    root = gen.settle(model.init, (model.top,), init_ops)
    if root is None:
        return SearchResult(Outcome.UNSOLVABLE)
    visited: set[tuple[int, tuple[int, ...]]] = {root}
    bounded = False
    # stack of (successor iterator, ops that led to this node)
    path_ops: list[list[Op]] = [init_ops]
    state, net = root
    if not net:
        if model.goal_holds(state):
            return SearchResult(Outcome.SOLVED, init_ops)
        return SearchResult(Outcome.UNSOLVABLE)
    stack: list[Iterator[tuple[int, tuple[int, ...], list[Op], float]]] = [
        _sorted_successors(gen, state, net)
    ]
    while stack:
        limits.tick()
        budget -= 1
        if budget == 0 or (limits.expanded & 0xFF == 0 and time.monotonic() > stop_at):
            return SearchResult(Outcome.BOUNDED)
        child = next(stack[-1], None)
        if child is None:
            stack.pop()
            path_ops.pop()
            continue
        s2, n2, ops, _ = child
        limits.generated += 1
        if not n2:
            if model.goal_holds(s2):
                out: list[Op] = [op for step in path_ops for op in step]
                out.extend(ops)
                return SearchResult(Outcome.SOLVED, out)
            continue
        k = (s2, n2)
        if k in visited:
            continue
        if len(n2) > bound:
            bounded = True
            continue
        visited.add(k)
        path_ops.append(ops)
        stack.append(_sorted_successors(gen, s2, n2))
    return SearchResult(Outcome.BOUNDED if bounded else Outcome.UNSOLVABLE)


def _sorted_successors(
    gen: _TO, state: int, net: tuple[int, ...]
) -> Iterator[tuple[int, tuple[int, ...], list[Op], float]]:
    # methods are pre-sorted by their refinement cost, so generation order is heuristic order
    return gen.successors(state, net)


import os
_MODE = os.environ.get("HMODE", "0")


def _key(h: float, n: int, c: int, j: int) -> tuple[float, int, int, int]:
    if _MODE == "1":
        return (h, 0, -c, j)
    if _MODE == "2":
        return (h, n, -c, j)
    return (h, n, c, j)


def _gbfs(
    model: GroundModel,
    limits: Limits,
    total_order: bool,
    h: list[float],
    dfs: bool = False,
) -> SearchResult:
    """Greedy best-first (or, with ``dfs``, depth-first) search on either representation."""
    nodes_parent: list[int] = []
    nodes_ops: list[list[Op]] = []
    counter = itertools.count()
    hs = StateAware(model) if len(model.methods) + len(model.actions) <= STATE_HEURISTIC_LIMIT else None

    def path(i: int) -> list[Op]:
        out: list[list[Op]] = []
        while i >= 0:
            out.append(nodes_ops[i])
            i = nodes_parent[i]
        return [op for step in reversed(out) for op in step]

    if total_order:
        gto = _TO(model, h)
        init_ops: list[Op] = []
        r = gto.settle(model.init, (model.top,), init_ops)
        if r is None:
            return SearchResult(Outcome.UNSOLVABLE)
        root_state, root_net = r
        if not root_net:
            ok = model.goal_holds(root_state)
            return SearchResult(Outcome.SOLVED if ok else Outcome.UNSOLVABLE, init_ops)
        visited_to: set[tuple[int, tuple[int, ...]]] = {(root_state, root_net)}
        nodes_parent.append(-1)
        nodes_ops.append(init_ops)
        states: list[int] = [root_state]
        nets_to: list[tuple[int, ...]] = [root_net]
        heap: list[tuple[float, int, int, int]] = [(0.0, 0, next(counter), 0)]
        while heap:
            _, _, _, i = heapq.heappop(heap)
            limits.tick()
            for s2, n2, ops, cost in gto.successors(states[i], nets_to[i]):
                limits.generated += 1
                if not n2:
                    if model.goal_holds(s2):
                        return SearchResult(Outcome.SOLVED, path(i) + ops)
                    continue
                k = (s2, n2)
                if k in visited_to:
                    continue
                visited_to.add(k)
                hh = hs(s2, n2) if hs is not None else sum(h[t] for t in n2)
                if hh == INF:
                    continue
                j = len(states)
                states.append(s2)
                nets_to.append(n2)
                nodes_parent.append(i)
                nodes_ops.append(ops)
                heapq.heappush(heap, _key(hh, len(n2), next(counter), j))
        return SearchResult(Outcome.UNSOLVABLE)

    gpo = _PO(model, h)
    root = gpo.initial()
    visited_po: set[tuple[int, tuple[tuple[int, tuple[int, ...]], ...]]] = {
        (model.init, root.canonical())
    }
    states = [model.init]
    nets_po: list[_PONet] = [root]
    nodes_parent.append(-1)
    nodes_ops.append([])
    if dfs:
        stack: list[tuple[int, Iterator[tuple[int, _PONet, list[Op], float]]]] = [
            (0, gpo.successors(model.init, root))
        ]
        while stack:
            limits.tick()
            i, it = stack[-1]
            child = next(it, None)
            if child is None:
                stack.pop()
                continue
            s2, n2, ops, _ = child
            limits.generated += 1
            if not n2.tasks:
                if model.goal_holds(s2):
                    return SearchResult(Outcome.SOLVED, path(i) + ops, total_order=False)
                continue
            k2 = (s2, n2.canonical())
            if k2 in visited_po:
                continue
            visited_po.add(k2)
            j = len(states)
            states.append(s2)
            nets_po.append(n2)
            nodes_parent.append(i)
            nodes_ops.append(ops)
            stack.append((j, gpo.successors(s2, n2)))
        return SearchResult(Outcome.UNSOLVABLE, total_order=False)
    heap2: list[tuple[float, int, int, int]] = [(0.0, 0, next(counter), 0)]
    while heap2:
        _, _, _, i = heapq.heappop(heap2)
        limits.tick()
        for s2, n2, ops, cost in gpo.successors(states[i], nets_po[i]):
            limits.generated += 1
            if not n2.tasks:
                if model.goal_holds(s2):
                    return SearchResult(Outcome.SOLVED, path(i) + ops, total_order=False)
                continue
            k2 = (s2, n2.canonical())
            if k2 in visited_po:
                continue
            visited_po.add(k2)
            if hs is not None:
                cost = hs(s2, list(n2.tasks.values()))
                if cost == INF:
                    continue
            j = len(states)
            states.append(s2)
            nets_po.append(n2)
            nodes_parent.append(i)
            nodes_ops.append(ops)
            heapq.heappush(heap2, _key(cost, len(n2.tasks), next(counter), j))
    return SearchResult(Outcome.UNSOLVABLE, total_order=False)


def search(model: GroundModel, limits: Limits, strategy: str = "auto") -> SearchResult:
    """Search ``model`` within ``limits``.

    ``strategy``: ``"auto"`` (DFS, then GBFS), ``"dfs"``, ``"gbfs"``.
    """
    h = min_actions(model)
    if not model.goal_possible or h[model.top] == INF:
        return SearchResult(Outcome.UNSOLVABLE, total_order=model.total_order)
    to = model.total_order
    if time.monotonic() > limits.deadline:
        return SearchResult(Outcome.TIMEOUT, total_order=to, search=strategy)
    try:
        if strategy == "gbfs":
            r = _gbfs(model, limits, to, h)
            r.search = "gbfs"
            return r
        if to:
            gen = _TO(model, h)
            if strategy == "dfs":
                r = _dfs_to(gen, model, limits, bound=1 << 30, stop_at=INF)
                r.search = "dfs"
                return r
            start = time.monotonic()
            share = start + max(0.0, limits.deadline - start) * DFS_TIME_SHARE
            bound = max(256, 8 * max((len(m.subtasks) for m in model.methods), default=1))
            r = _dfs_to(gen, model, limits, bound=bound, stop_at=share, budget=DFS_BUDGET)
            if r.outcome != Outcome.BOUNDED:
                r.search = "dfs"
                return r
            r = _gbfs(model, limits, True, h)
            r.search = "dfs+gbfs"
            return r
        r = _gbfs(model, limits, False, h, dfs=strategy == "dfs")
        r.search = "dfs" if strategy == "dfs" else "gbfs"
        return r
    except _Stop as stop:
        return SearchResult(stop.outcome, total_order=to, search=strategy)
