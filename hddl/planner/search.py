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

Search (``auto``): iterative-deepening depth-first search (successors in increasing heuristic
order, ties in method order; a network-length bound multiplied by 4 whenever it was hit)
interleaved at equal CPU time with greedy best-first search on the state-aware heuristic,
another on the relaxed composition (:mod:`.relaxed`; both prune partially ordered networks
that a relaxed progression respecting the ordering cannot finish), and,
on totally ordered models, with tabled progression and orbit search (:mod:`.tabled`; on
those with a state goal, such as the achieve-goals wrapper, the tabled and orbit searches get
larger shares, :data:`GOAL_WEIGHTS`).  The first that finds a plan or exhausts its space
decides; exhausting the space without hitting a bound proves the problem unsolvable.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import field
from typing import TYPE_CHECKING, Any, Protocol, TypeVar, Union

from .grounding import GroundModel
from .heuristic import StateAware, min_actions
from .limits import Limits, Stop
from .relaxed import OrderedReachability, RelaxedComposition
from .symmetry import Symmetry
from .tabled import tabled_search

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Limits", "Outcome", "SearchResult", "Stop", "search"]

INF = float("inf")
#: models up to this many methods plus actions get the state-aware heuristic in best-first search
STATE_HEURISTIC_LIMIT = 100_000
#: models up to this many methods plus actions get a best-first search on the relaxed
#: composition (:mod:`.relaxed`) in "auto"; its exploration costs that much per state
RC_LIMIT = 20_000
#: the first network-length bound of the iterative-deepening DFS in "auto", and the last
DFS_BOUND = 256
DFS_MAX_BOUND = 1 << 16


class Outcome:
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    MEMOUT = "memout"
    #: the search stopped at a bound (DFS network length): nothing proven
    BOUNDED = "bounded"
    #: the node budget (``max_nodes``) was used up
    NODE_LIMIT = "node-limit"


# operations along a solution path
#   total order: ("m", method) and ("a", action) applied at the head
#   partial order: ("m", occ, method, child occs) and ("a", occ, action)
Op = Union[tuple[str, int], tuple[str, int, int], tuple[str, int, int, tuple[int, ...]]]  # noqa: UP007


@dataclass(slots=True)
class SearchResult:
    outcome: str
    ops: list[Op] = field(default_factory=list)
    total_order: bool = True
    search: str = ""
    #: why a search gave up (BOUNDED) without deciding, for the message
    note: str = ""


# --------------------------------------------------------------------------------------------
# network representations

N = TypeVar("N")


class _Rep(Protocol[N]):
    """What the drivers need from a network representation."""

    def initial(self, state: int, ops: list[Op]) -> tuple[int, N] | None: ...

    def successors(self, state: int, net: N) -> Iterator[tuple[int, N, list[Op]]]: ...

    def key(self, net: N) -> object: ...

    def tasks(self, net: N) -> Sequence[int]: ...

    def size(self, net: N) -> int: ...


def _method_order(model: GroundModel, h: list[float]) -> list[list[int]]:
    """Per compound task, its refinable methods, cheapest refinement first (ties: source)."""
    out: list[list[int]] = []
    for t in model.tasks:
        costs = [(sum(h[s] for s in model.methods[mi].subtasks), mi) for mi in t.methods]
        out.append([mi for c, mi in sorted(costs) if c < INF])
    return out


class _TO:
    """Totally ordered networks: tuples of task ids, progressed at the head."""

    def __init__(self, model: GroundModel, h: list[float]) -> None:
        self.na = len(model.actions)
        na = self.na
        self.actions = model.actions
        self.order = [
            [(mi, model.methods[mi].subtasks) for mi in ms] for ms in _method_order(model, h)
        ]
        # per compound task, the precondition masks of its methods' leading actions, or None
        # when some method does not start with a plain action (then the look-ahead says yes)
        self.leads: list[list[tuple[int, int]] | None] = []
        for ms in self.order:
            leads: list[tuple[int, int]] | None = []
            for _, subs in ms:
                first = model.actions[subs[0]] if subs and subs[0] < na else None
                if first is None or first.pre_extra:
                    leads = None
                    break
                assert leads is not None
                leads.append((first.pre_pos, first.pre_neg))
            self.leads.append(leads)

    def viable(self, state: int, task: int) -> bool:
        """One-step look-ahead for the compound task at the head: in a total order it is
        decomposed in this very state, so if every method starts with an action that is
        inapplicable here, the network is a dead end."""
        leads = self.leads[task - self.na]
        if leads is None:
            return True
        return any(state & pos == pos and not state & neg for pos, neg in leads)

    def settle(
        self, state: int, net: tuple[int, ...], ops: list[Op]
    ) -> tuple[int, tuple[int, ...]] | None:
        """Apply the actions at the head (no choice in a total order); None if one fails."""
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

    def initial(self, state: int, ops: list[Op]) -> tuple[int, tuple[int, ...]] | None:
        return self.settle(state, (self.na,), ops)

    def successors(
        self, state: int, net: tuple[int, ...]
    ) -> Iterator[tuple[int, tuple[int, ...], list[Op]]]:
        rest = net[1:]
        for mi, subs in self.order[net[0] - self.na]:
            ops: list[Op] = [("m", mi)]
            r = self.settle(state, subs + rest, ops)
            if r is not None and (not r[1] or self.viable(r[0], r[1][0])):
                yield r[0], r[1], ops

    def key(self, net: tuple[int, ...]) -> object:
        return net

    def tasks(self, net: tuple[int, ...]) -> Sequence[int]:
        return net

    def size(self, net: tuple[int, ...]) -> int:
        return len(net)


@dataclass(slots=True, frozen=True)
class _PONet:
    """occurrence -> task, occurrence -> predecessors (kept transitively closed)."""

    tasks: dict[int, int]
    preds: dict[int, frozenset[int]]

    def canonical(self) -> tuple[tuple[int, tuple[int, ...]], ...]:
        """The network up to renaming occurrences: occurrences sorted by a structural hash
        (task and the hashes of its predecessors), edges listed as ranks in that order.  Equal
        keys always mean isomorphic networks (the key spells the whole graph out); isomorphic
        networks whose hashes tie may still get different keys, which only costs duplicates."""
        occs = sorted(self.tasks, key=lambda o: len(self.preds[o]))
        sig: dict[int, int] = {}
        for o in occs:  # a predecessor has strictly fewer predecessors (closure)
            sig[o] = hash((self.tasks[o], tuple(sorted(sig[p] for p in self.preds[o]))))
        order = sorted(self.tasks, key=lambda o: (sig[o], self.tasks[o]))
        rank = {o: i for i, o in enumerate(order)}
        return tuple(
            (self.tasks[o], tuple(sorted(rank[p] for p in self.preds[o]))) for o in order
        )


class _PO:
    """Partially ordered networks.  When an unconstrained compound task exists, only the oldest
    one is decomposed (decompositions commute with progressions, and method preconditions are
    hidden actions, so no plan is lost); otherwise each applicable unconstrained action."""

    def __init__(self, model: GroundModel, h: list[float]) -> None:
        self.model = model
        self.na = len(model.actions)
        self.counter = itertools.count(1)
        self.order = _method_order(model, h)

    def initial(self, state: int, ops: list[Op]) -> tuple[int, _PONet] | None:
        return state, _PONet({0: self.na}, {0: frozenset()})

    def successors(self, state: int, net: _PONet) -> Iterator[tuple[int, _PONet, list[Op]]]:
        na = self.na
        frontier = sorted(o for o, p in net.preds.items() if not p)
        compound = [o for o in frontier if net.tasks[o] >= na]
        if compound:
            occ = compound[0]
            outer = net.preds[occ]
            for mi in self.order[net.tasks[occ] - na]:
                m = self.model.methods[mi]
                kids = tuple(next(self.counter) for _ in m.subtasks)
                kidset = frozenset(kids)
                tasks = dict(net.tasks)
                del tasks[occ]
                preds: dict[int, frozenset[int]] = {}
                for o, p in net.preds.items():
                    if o != occ:
                        preds[o] = (p - {occ}) | kidset if occ in p else p
                for i, (k, s) in enumerate(zip(kids, m.subtasks, strict=True)):
                    tasks[k] = s
                    inner = kids[:i] if m.preds is None else (kids[j] for j in m.preds[i])
                    preds[k] = outer | frozenset(inner)
                yield state, _PONet(tasks, preds), [("m", occ, mi, kids)]
            return
        for occ in frontier:
            a = self.model.actions[net.tasks[occ]]
            if not a.applicable(state):
                continue
            tasks = dict(net.tasks)
            del tasks[occ]
            preds = {o: (p - {occ} if occ in p else p) for o, p in net.preds.items() if o != occ}
            yield a.apply(state), _PONet(tasks, preds), [("a", occ, net.tasks[occ])]

    def key(self, net: _PONet) -> object:
        return net.canonical()

    def tasks(self, net: _PONet) -> Sequence[int]:
        return list(net.tasks.values())

    def size(self, net: _PONet) -> int:
        return len(net.tasks)


# --------------------------------------------------------------------------------------------
# drivers


def _path(parents: list[int], node_ops: list[list[Op]], i: int) -> list[Op]:
    out: list[list[Op]] = []
    while i >= 0:
        out.append(node_ops[i])
        i = parents[i]
    return [op for step in reversed(out) for op in step]


def _start(rep: _Rep[N], model: GroundModel) -> tuple[int, N, list[Op]] | SearchResult:
    """The root node (state, network, the ops that led to it), or the result when the
    initial network already settles the problem (it cannot start, or it is empty)."""
    init_ops: list[Op] = []
    root = rep.initial(model.init, init_ops)
    if root is None:
        return SearchResult(Outcome.UNSOLVABLE)
    state, net = root
    if not rep.size(net):
        ok = model.goal_holds(state)
        return SearchResult(Outcome.SOLVED if ok else Outcome.UNSOLVABLE, init_ops)
    return state, net, init_ops


Run = Generator[None, None, SearchResult]
#: the search generators yield control every this many expansions (for the portfolio)
SLICE = 256
#: the portfolio shares (relative to 1 for DFS and GBFS) on totally ordered models with a
#: state goal
GOAL_WEIGHTS = {"tabled": 4.0, "orbit": 4.0}
#: best-first search also yields every this many evaluated successors
GEN_SLICE = 512


def _dfs(rep: _Rep[N], model: GroundModel, limits: Limits, bound: int = 1 << 62) -> Run:
    """Depth-first search with a global visited set (complete on finite spaces).  Networks
    longer than ``bound`` are cut off; then exhausting the space proves nothing and the outcome
    is BOUNDED instead of UNSOLVABLE."""
    start = _start(rep, model)
    if isinstance(start, SearchResult):
        return start
    state, net, init_ops = start
    visited: set[tuple[int, object]] = {(state, rep.key(net))}
    bounded = False
    path_ops: list[list[Op]] = [init_ops]
    stack = [rep.successors(state, net)]
    count = 0
    while stack:
        limits.tick()
        count += 1
        if count % SLICE == 0:
            yield None
        child = next(stack[-1], None)
        if child is None:
            stack.pop()
            path_ops.pop()
            continue
        s2, n2, ops = child
        limits.generated += 1
        size = rep.size(n2)
        if not size:
            if model.goal_holds(s2):
                return SearchResult(Outcome.SOLVED, [op for st in path_ops for op in st] + ops)
            continue
        k = (s2, rep.key(n2))
        if k in visited:
            continue
        if size > bound:
            bounded = True
            continue
        visited.add(k)
        path_ops.append(ops)
        stack.append(rep.successors(s2, n2))
    return SearchResult(Outcome.BOUNDED if bounded else Outcome.UNSOLVABLE)


def _deepening(rep: _Rep[N], model: GroundModel, limits: Limits, bound: int) -> Run:
    """DFS with the network-length bound multiplied by 4 each time it was hit (the visited set
    starts afresh), up to ``DFS_MAX_BOUND``."""
    while True:
        r = yield from _dfs(rep, model, limits, bound)
        if r.outcome != Outcome.BOUNDED or bound >= DFS_MAX_BOUND:
            return r
        bound *= 4


def _run(gen: Run) -> SearchResult:
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value  # type: ignore[no-any-return]


def _portfolio(
    runs: dict[str, Run], limits: Limits, weights: dict[str, float] | None = None
) -> tuple[SearchResult, str]:
    """Interleave the searches, giving each the same CPU time (without a deadline: the same
    number of expansions, so the run does not depend on the machine) times its weight (1 when
    not given); the first that solves the problem or proves it unsolvable decides.  One that
    gave up (BOUNDED) leaves the others."""
    share = weights or {}
    spent = dict.fromkeys(runs, 0.0)
    names = "+".join(runs)
    by_work = limits.by_work
    while runs:
        name = min(runs, key=lambda n: (spent[n], n))
        t = float(limits.expanded) if by_work else limits.clock()
        try:
            next(runs[name])
        except StopIteration as stop:
            r: SearchResult = stop.value
            if r.outcome != Outcome.BOUNDED:
                return r, name
            del runs[name]
        spent[name] += ((float(limits.expanded) if by_work else limits.clock()) - t) / share.get(name, 1.0)
    return SearchResult(Outcome.BOUNDED), names


def _gbfs(
    rep: _Rep[N], model: GroundModel, limits: Limits, h: list[float], heuristic: str = "state"
) -> Run:
    """Greedy best-first search on the state-aware heuristic (the static one on large models)
    or, with ``heuristic="rc"``, on the relaxed composition's FF estimate (:mod:`.relaxed`);
    ties go to smaller networks, then to the newer node.  Dead ends (infinite estimate) are
    dropped, which is sound: the estimate is infinite only when no refinement can succeed."""
    small = len(model.methods) + len(model.actions) <= STATE_HEURISTIC_LIMIT
    hs: Callable[[int, Sequence[int]], float] | None = None
    if heuristic == "rc":
        hs = RelaxedComposition(model)
    elif small:
        hs = StateAware(model)
    # partially ordered networks: the relaxed progression that respects their ordering prunes
    # what the unordered estimates cannot see (a method precondition only later tasks achieve)
    dead: Callable[[int, Any], bool] | None = None
    if isinstance(rep, _PO) and small:
        ordered = OrderedReachability(model)
        dead = lambda st, n: ordered.dead(st, n.tasks, n.preds)  # noqa: E731
    start = _start(rep, model)
    if isinstance(start, SearchResult):
        return start
    state, net, init_ops = start
    visited: set[tuple[int, object]] = {(state, rep.key(net))}
    parents: list[int] = [-1]
    node_ops: list[list[Op]] = [init_ops]
    states: list[int] = [state]
    nets: list[N] = [net]
    counter = itertools.count()
    heap: list[tuple[float, int, int, int]] = [(0.0, 0, next(counter), 0)]
    count = gen = 0
    while heap:
        i = heapq.heappop(heap)[3]
        limits.tick()
        count += 1
        if count % SLICE == 0:
            yield None
        for s2, n2, ops in rep.successors(states[i], nets[i]):
            limits.generated += 1
            gen += 1
            if not gen % GEN_SLICE:
                # a wide expansion (thousands of successors, each evaluated) yields too, or it
                # would hold the portfolio for a whole slice of expansions
                yield None
            size = rep.size(n2)
            if not size:
                if model.goal_holds(s2):
                    return SearchResult(Outcome.SOLVED, _path(parents, node_ops, i) + ops)
                continue
            k = (s2, rep.key(n2))
            if k in visited:
                continue
            visited.add(k)
            ts = rep.tasks(n2)
            value = hs(s2, ts) if hs is not None else sum(h[t] for t in ts)
            if value == INF or (dead is not None and dead(s2, n2)):
                continue
            j = len(states)
            states.append(s2)
            nets.append(n2)
            parents.append(i)
            node_ops.append(ops)
            heapq.heappush(heap, (value, size, -next(counter), j))
    return SearchResult(Outcome.UNSOLVABLE)


def _symmetry(model: GroundModel, *, fix_goal: bool = False) -> Symmetry | None:
    """Object symmetries worth an orbit search (with ``fix_goal``: those that keep the goal,
    when it is a conjunction of literals), or None."""
    if model.structure is None or (fix_goal and model.goal_extra):
        return None
    sym = Symmetry(model, fix_goal=fix_goal)
    return None if sym.trivial else sym


def _orbit(model: GroundModel, limits: Limits, h: list[float], sym: Symmetry) -> Run:
    """Orbit search under all renamings; when it meets a class where a renaming of the goal
    holds (which proves nothing), orbit search again under the renamings that keep the goal,
    which is complete (fewer merges, so it is kept for when the first gives up)."""
    r = yield from tabled_search(model, limits, h, sym)
    if r.outcome != Outcome.BOUNDED or r.note:
        return r
    exact = _symmetry(model, fix_goal=True)
    if exact is None:
        r.note = ("the orbit search met a state where a renaming of the goal holds, and no "
                  "renaming keeps the goal")
        return r
    return (yield from tabled_search(model, limits, h, exact))


def search(model: GroundModel, limits: Limits, strategy: str = "auto") -> SearchResult:
    """Search ``model`` within ``limits``; ``strategy`` is ``"auto"``, ``"dfs"``, ``"gbfs"``,
    ``"gbfs-rc"`` or ``"tabled"`` or ``"orbit"`` (a totally ordered model).

    ``auto`` interleaves, at equal CPU time, iterative-deepening DFS (fast per node, proves
    unsolvability of finite spaces quickly), greedy best-first search (guided by the
    state-aware heuristic, copes with deep recursion), greedy best-first search on the
    relaxed composition (the FF estimate over the hierarchy and the
    state, :mod:`.relaxed`) and, on totally ordered models, tabled
    progression (decides left recursion and large wrapper spaces) and -- when objects are
    interchangeable -- orbit search, which proves goals out of reach of every renaming.
    """
    h = min_actions(model)
    to = model.total_order
    if not model.goal_possible or h[model.top] == INF:
        return SearchResult(Outcome.UNSOLVABLE, total_order=to, search=strategy)
    if limits.clock() > limits.deadline:
        return SearchResult(Outcome.TIMEOUT, total_order=to, search=strategy)

    def rep() -> _Rep[Any]:
        return _TO(model, h) if to else _PO(model, h)

    try:
        if strategy == "tabled":
            r, used = _run(tabled_search(model, limits, h)), "tabled"
        elif strategy == "orbit":
            sym = _symmetry(model)
            if sym is None:
                r = SearchResult(Outcome.BOUNDED, note="the orbit search found no object symmetry to use")
            else:
                r = _run(_orbit(model, limits, h, sym))
            used = "orbit"
        elif strategy == "gbfs":
            r, used = _run(_gbfs(rep(), model, limits, h)), "gbfs"
        elif strategy == "gbfs-rc":
            r, used = _run(_gbfs(rep(), model, limits, h, "rc")), "gbfs-rc"
        elif strategy == "dfs":
            r, used = _run(_dfs(rep(), model, limits)), "dfs"
        else:
            bound = max(DFS_BOUND, 8 * max((len(m.subtasks) for m in model.methods), default=1))
            runs: dict[str, Run] = {
                "dfs": _deepening(rep(), model, limits, bound),
                "gbfs": _gbfs(rep(), model, limits, h),
            }
            if len(model.methods) + len(model.actions) <= RC_LIMIT:
                # the estimate that sees the hierarchy and the state together (PANDA's rc2
                # FF): it guides where the TDG counts wander among interleavings or deep
                # decompositions
                runs["gbfs-rc"] = _gbfs(rep(), model, limits, h, "rc")
            if to:
                runs["tabled"] = tabled_search(model, limits, h)
                sym = _symmetry(model)
                if sym is not None:
                    runs["orbit"] = _orbit(model, limits, h, sym)
            # with a state goal (the achieve-goals wrapper above all) tabled search, the one
            # guided by the goal (a relaxed plan to it), and orbit search decide the hard
            # cases (plans and reachable renamed goals; renamed goals out of reach): they get
            # larger shares than the progression searches
            weights = GOAL_WEIGHTS if to and (model.goal_pos or model.goal_neg) else None
            r, used = _portfolio(runs, limits, weights)
    except Stop as stop:
        r, used = SearchResult(stop.outcome), strategy
    if r.outcome == Outcome.BOUNDED:  # all gave up: cannot happen with an unbounded GBFS
        r.outcome = Outcome.TIMEOUT
    r.total_order = to
    r.search = used
    return r
