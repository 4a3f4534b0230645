"""Heuristics from the task decomposition graph.

:func:`min_actions` gives, for every ground task, the least number of (visible) actions any
refinement of it contains: 1 for an action, 0 for a hidden method-precondition action, and for a
compound task the cheapest method's sum over its subtasks.  Infinity marks a task that cannot be
refined at all (a dead end).  The value of a network is the sum over its tasks; it never
overestimates the number of actions still to come.
"""

from __future__ import annotations

from collections.abc import Sequence

from .grounding import GroundModel

__all__ = ["closed_over_methods", "min_actions"]

INF = float("inf")


def closed_over_methods(
    model: GroundModel, per_action: list[int], per_method: list[int] | None = None
) -> list[int]:
    """Per task id, a bitset: ``per_action[i]`` for action ``i``, and for a compound task the
    union over every action reachable from it in the decomposition graph (a fixpoint over the
    methods) — and over ``per_method[j]`` of every method ``j`` reachable from it, if given."""
    out = list(per_action) + [0] * len(model.tasks)
    changed = True
    while changed:
        changed = False
        for j, m in enumerate(model.methods):
            r = out[m.task] if per_method is None else out[m.task] | per_method[j]
            for st in m.subtasks:
                r |= out[st]
            if r != out[m.task]:
                out[m.task] = r
                changed = True
    return out


def min_actions(model: GroundModel) -> list[float]:
    """Per task id, the least number of actions in a refinement (``inf``: unrefinable).

    A fixpoint of Bellman-Ford style relaxations over the methods; with non-negative costs it
    settles after at most as many rounds as the decomposition graph is deep.
    """
    h: list[float] = [0.0 if a.hidden else 1.0 for a in model.actions]
    h.extend(INF for _ in model.tasks)
    _relax(h, [(m.task, m.subtasks) for m in model.methods])
    return h


def _relax(h: list[float], methods: list[tuple[int, tuple[int, ...]]]) -> None:
    """Lower each compound task's cost in ``h`` to its cheapest method's (the sum of its
    subtasks' costs), to a fixpoint."""
    changed = True
    while changed:
        changed = False
        for task, subs in methods:
            c = 0.0
            for s in subs:
                c += h[s]
                if c == INF:
                    break
            if c < h[task]:
                h[task] = c
                changed = True


class StateAware:
    """A state-aware estimate for best-first search, in two parts.

    *Hierarchy*: the least number of actions per task as in :func:`min_actions`, but actions whose
    preconditions are unreachable in the delete relaxation (from the current state, using only the
    actions the network's tasks can still be refined into) cost infinity, and so does every task
    all of whose methods need such an action.  The network's value is the sum over its tasks.

    *Goal*: when the problem has a ``:goal``, the size of a relaxed plan (FF style: achievers
    chained back from the goal facts) in the same relaxation is added, so that recursive
    "achieve the goal" networks are steered towards the goal.

    Infinity marks a dead end: a task that cannot be refined, or an unreachable goal fact; both
    are sound (the relaxation over-approximates every continuation).  Hierarchy vectors are cached
    per (relevant actions, relaxed closure), which repeats a lot.
    """

    CACHE = 20_000

    def __init__(self, model: GroundModel) -> None:
        self.model = model
        na = len(model.actions)
        self.na = na
        # actions reachable in the decomposition graph from each task, as bitsets over actions
        self.reach = closed_over_methods(model, [1 << i for i in range(na)])
        self.pre = [a.pre_pos for a in model.actions]
        self.add = [a.may_add for a in model.actions]
        self.hidden = [a.hidden for a in model.actions]
        self.base = [0.0 if a.hidden else 1.0 for a in model.actions]
        self.methods = [(m.task, m.subtasks) for m in model.methods]
        self.goal = model.goal_pos
        self._acts: dict[int, tuple[list[int], list[int]]] = {}
        self._h: dict[tuple[int, int], list[float]] = {}
        self._closure: dict[tuple[int, int], tuple[int, list[int], dict[int, int]]] = {}

    def _actions(self, r: int) -> tuple[list[int], list[int]]:
        got = self._acts.get(r)
        if got is None:
            visible: list[int] = []
            hidden: list[int] = []
            x = r
            while x:
                low = x & -x
                i = low.bit_length() - 1
                x ^= low
                if self.add[i]:
                    visible.append(i)
                else:
                    hidden.append(i)
            got = (visible, hidden)
            if len(self._acts) < self.CACHE:
                self._acts[r] = got
        return got

    def _vector(self, r: int, reached: int, dead: list[int], hidden: list[int]) -> list[float]:
        key = (r, reached)
        hv = self._h.get(key)
        if hv is not None:
            return hv
        h: list[float] = list(self.base)
        for i in dead:
            h[i] = INF
        pre = self.pre
        for i in hidden:
            if reached & pre[i] != pre[i]:
                h[i] = INF
        h.extend(INF for _ in self.model.tasks)
        _relax(h, self.methods)
        if len(self._h) >= self.CACHE:
            self._h.clear()
        self._h[key] = h
        return h

    def _relax(self, state: int, r: int, visible: list[int]) -> tuple[int, list[int], dict[int, int]]:
        """The delete-relaxed closure of ``state`` under the actions ``visible``: the reached
        facts, the actions never enabled, and the first achiever of each new fact (by bit)."""
        key = (r, state)
        got = self._closure.get(key)
        if got is not None:
            return got
        pre, add = self.pre, self.add
        track = bool(self.goal)
        reached = state
        achiever: dict[int, int] = {}
        pending = visible
        grow = True
        while grow:
            grow = False
            rest: list[int] = []
            for i in pending:
                if reached & pre[i] == pre[i]:
                    new = add[i] & ~reached
                    if new:
                        reached |= new
                        grow = True
                        if track:
                            while new:
                                low = new & -new
                                achiever[low] = i
                                new ^= low
                else:
                    rest.append(i)
            pending = rest
        got = (reached, pending, achiever)
        if len(self._closure) >= self.CACHE:
            self._closure.clear()
        self._closure[key] = got
        return got

    def __call__(self, state: int, tasks: Sequence[int]) -> float:
        r = 0
        reach = self.reach
        for t in set(tasks):
            r |= reach[t]
        visible, hidden = self._actions(r)
        reached, dead, achiever = self._relax(state, r, visible)
        goal = self.goal
        if reached & goal != goal:
            return INF
        hv = self._vector(r, reached, dead, hidden)
        total = 0.0
        for t in tasks:
            total += hv[t]
        if total == INF or not goal:
            return total
        # relaxed plan for the goal facts that do not hold yet
        pre = self.pre
        open_facts = goal & ~state
        used: set[int] = set()
        while open_facts:
            low = open_facts & -open_facts
            open_facts ^= low
            i = achiever[low]
            if i in used:
                continue
            used.add(i)
            open_facts |= pre[i] & ~state
        return total + len(used)
