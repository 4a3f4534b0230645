"""Heuristics from the task decomposition graph.

:func:`min_actions` gives, for every ground task, the least number of (visible) actions any
refinement of it contains: 1 for an action, 0 for a hidden method-precondition action, and for a
compound task the cheapest method's sum over its subtasks.  Infinity marks a task that cannot be
refined at all (a dead end).  The value of a network is the sum over its tasks; it never
overestimates the number of actions still to come.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..ground import GroundModel

__all__ = ["min_actions"]

INF = float("inf")


def min_actions(model: GroundModel) -> list[float]:
    """Per task id, the least number of actions in a refinement (``inf``: unrefinable).

    A fixpoint of Bellman-Ford style relaxations over the methods; with non-negative costs it
    settles after at most as many rounds as the decomposition graph is deep.
    """
    h: list[float] = [0.0 if a.hidden else 1.0 for a in model.actions]
    h.extend(INF for _ in model.tasks)
    methods = [(m.task, m.subtasks) for m in model.methods]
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
    return h


class StateAware:
    """The least number of actions per task, recomputed in a state: actions whose preconditions
    are unreachable in the delete relaxation (using only the actions the network can still
    produce) cost infinity, and so do tasks all of whose methods need one.  A network that needs
    a dead task, or whose goal facts are unreachable, is a dead end.

    Per node it costs a relaxed fixpoint over the reachable actions plus one pass over the
    methods, so the planner uses it only on models of moderate size.
    """

    def __init__(self, model: GroundModel) -> None:
        self.model = model
        na = len(model.actions)
        self.na = na
        nt = na + len(model.tasks)
        # actions reachable in the decomposition graph from each task, as bitsets over actions
        reach: list[int] = [1 << i for i in range(na)] + [0] * len(model.tasks)
        changed = True
        while changed:
            changed = False
            for m in model.methods:
                r = reach[m.task]
                for s in m.subtasks:
                    r |= reach[s]
                if r != reach[m.task]:
                    reach[m.task] = r
                    changed = True
        self.reach = reach
        self.pre = [a.pre_pos for a in model.actions]
        self.add = []
        for a in model.actions:
            add = a.add
            for c in a.cond:
                add |= c[3]
            self.add.append(add)
        self.base = [0.0 if a.hidden else 1.0 for a in model.actions]
        # methods grouped for the fixpoint, in topological-ish order (leaves first helps)
        self.methods = [(m.task, m.subtasks) for m in model.methods]
        self.nt = nt

    def __call__(self, state: int, tasks: Sequence[int]) -> float:
        na = self.na
        r = 0
        for t in set(tasks):
            r |= self.reach[t]
        acts = [i for i in range(na) if r >> i & 1]
        reached = state
        pending = acts
        pre, add = self.pre, self.add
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
        model = self.model
        if reached & model.goal_pos != model.goal_pos:
            return INF
        h: list[float] = list(self.base)
        for i in pending:
            h[i] = INF
        h.extend(INF for _ in model.tasks)
        changed = True
        while changed:
            changed = False
            for task, subs in self.methods:
                c = 0.0
                for s in subs:
                    c += h[s]
                    if c == INF:
                        break
                if c < h[task]:
                    h[task] = c
                    changed = True
        total = 0.0
        for t in tasks:
            total += h[t]
        return total
