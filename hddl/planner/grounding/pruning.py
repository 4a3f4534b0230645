"""Pass 4, pruning: relaxed reachability of the ground actions, bottom-up removal of what
cannot be refined and top-down reachability from the top task, to a fixpoint; then dense
renumbering."""

from __future__ import annotations

from ..limits import Limits
from .model import GroundAction, GroundMethod, GroundModel, GroundTask


def _prune(model: GroundModel, limits: Limits | None = None) -> GroundModel:
    """Iterate relaxed action reachability, bottom-up removal of unrefinable tasks and
    top-down reachability from the top task to a fixpoint, then renumber everything densely."""
    step = (limits or Limits()).step
    na = len(model.actions)
    nt = len(model.tasks)
    nm = len(model.methods)
    alive_m = [True] * nm
    methods_of: list[list[int]] = [[] for _ in range(nt)]
    users: list[list[int]] = [[] for _ in range(na + nt)]
    for mi, m in enumerate(model.methods):
        step()
        methods_of[m.task - na].append(mi)
        for s in set(m.subtasks):
            users[s].append(mi)
    alive = [True] * (na + nt)  # unified task-id space: actions, then compound tasks
    pres = [a.pre_pos for a in model.actions]
    adds = [a.may_add for a in model.actions]

    def bottom_up() -> bool:
        """Least fixpoint: an action is refinable when alive, a method when all its subtasks
        are, a compound task when one of its methods is.  Kills the rest; True if any died."""
        ok = [False] * (na + nt)
        missing = [0] * nm
        todo: list[int] = []
        for i in range(na):
            if alive[i]:
                ok[i] = True
                todo.append(i)
        for mi, m in enumerate(model.methods):
            if alive_m[mi]:
                missing[mi] = len(set(m.subtasks))
                if missing[mi] == 0 and not ok[m.task]:
                    ok[m.task] = True
                    todo.append(m.task)
        while todo:
            x = todo.pop()
            step()
            for mi in users[x]:
                if alive_m[mi]:
                    missing[mi] -= 1
                    if missing[mi] == 0:
                        t = model.methods[mi].task
                        if not ok[t]:
                            ok[t] = True
                            todo.append(t)
        died = False
        for mi in range(nm):
            if alive_m[mi] and missing[mi] > 0:
                alive_m[mi] = False
                died = True
        for x in range(na, na + nt):
            if alive[x] and not ok[x]:
                alive[x] = False
                died = True
        return died

    while True:
        step()
        # relaxed reachability of the live actions from the initial state
        reached = model.init
        pending = [i for i in range(na) if alive[i] and adds[i]]
        grow = True
        while grow:
            grow = False
            rest: list[int] = []
            for i in pending:
                step()
                if reached & pres[i] == pres[i]:
                    if adds[i] & ~reached:
                        reached |= adds[i]
                        grow = True
                else:
                    rest.append(i)
            pending = rest
        # actions without add effects (method preconditions among them) only need checking once
        pending += [
            i for i in range(na) if alive[i] and not adds[i] and reached & pres[i] != pres[i]
        ]
        for i in pending:
            alive[i] = False
        died = bottom_up()
        # top-down from the top task
        seen = [False] * (na + nt)
        reach_m = [False] * nm
        if alive[na]:
            seen[na] = True
            todo = [na]
            while todo:
                t = todo.pop()
                step()
                for mi in methods_of[t - na]:
                    if not alive_m[mi]:
                        continue
                    reach_m[mi] = True
                    for s in model.methods[mi].subtasks:
                        if not seen[s]:
                            seen[s] = True
                            if s >= na:
                                todo.append(s)
        removed = False
        for x in range(na + nt):
            if alive[x] and not seen[x]:
                alive[x] = False
                removed = True
        for mi in range(nm):
            if alive_m[mi] and not reach_m[mi]:
                alive_m[mi] = False
        if not pending and not removed and not died:
            break
        if not any(alive[i] for i in range(na)) and not alive[na]:
            break
    alive_a = alive[:na]
    alive_t = alive[na:]
    # renumber
    amap: dict[int, int] = {}
    actions: list[GroundAction] = []
    for i in range(na):
        if alive_a[i]:
            amap[i] = len(actions)
            actions.append(model.actions[i])
    tmap: dict[int, int] = {}
    tasks: list[GroundTask] = []
    # the top task keeps index 0 even when it is dead (the problem is then unsolvable)
    for i in range(nt):
        if alive_t[i] or i == 0:
            tmap[i] = len(tasks)
            old = model.tasks[i]
            tasks.append(GroundTask(old.name, old.args))
    new_na = len(actions)

    def remap(s: int) -> int:
        return amap[s] if s < na else new_na + tmap[s - na]

    methods: list[GroundMethod] = []
    for mi, m in enumerate(model.methods):
        if not alive_m[mi]:
            continue
        step()
        gm = GroundMethod(
            m.name, remap(m.task), tuple(remap(s) for s in m.subtasks), m.preds, m.args
        )
        tasks[gm.task - new_na].methods.append(len(methods))
        methods.append(gm)
    model.actions = actions
    model.tasks = tasks
    model.methods = methods
    return model

