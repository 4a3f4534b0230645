"""Heuristics from the task decomposition graph.

:func:`min_actions` gives, for every ground task, the least number of (visible) actions any
refinement of it contains: 1 for an action, 0 for a hidden method-precondition action, and for a
compound task the cheapest method's sum over its subtasks.  Infinity marks a task that cannot be
refined at all (a dead end).  The value of a network is the sum over its tasks; it never
overestimates the number of actions still to come.
"""

from __future__ import annotations

from ..ground import GroundModel

__all__ = ["min_actions"]

INF = float("inf")


def min_actions(model: GroundModel) -> list[float]:
    """Per task id, the least number of actions in a refinement (``inf``: unrefinable).

    A fixpoint of Bellman-Ford style relaxations over the methods; with non-negative costs it
    settles after at most as many rounds as the decomposition graph is deep.
    """
    na = len(model.actions)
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
    del na
    return h
