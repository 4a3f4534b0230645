"""Grounding for task insertion and explanation: every reachable action, and the root's networks.

The ordinary grounder (:func:`hddl.planner.grounding.ground`) instantiates only the actions some method
uses and prunes with relaxed reachability over those actions alone.  Task insertion may apply
*any* action, so an action only reachable through another, inserted action must survive, and so
must the methods that need it.  Rather than changing the grounder, the domain and problem are
rewritten before grounding:

* a compound task ``__tihtn_insertion`` gets one method ``__tihtn_insert_<action>`` per action
  (the action's parameters, the action as the only subtask): grounding bottom-up joins it
  against the relaxed-reachable bindings of the action, so every reachable ground action is
  instantiated, and the grounder's relaxed-reachability pruning runs over all of them;
* the problem's initial network becomes the one task ``__tihtn_root`` with two methods:
  ``__tihtn_network`` (the original network, its ``:parameters`` as method parameters) and
  ``__tihtn_any`` (the insertion task), which keeps the insertion methods reachable from the
  top.  After grounding, ``__tihtn_any`` is removed from the model again, so searching the
  model is searching the original problem.

:func:`finish_plan` turns a plan built on that model back into one over the original problem:
the ``__tihtn_root`` line is dropped (its children become the roots), wrapper lines named by the
caller are flattened, inserted steps are spliced in, and ids are renumbered (steps ``0..n-1`` in
execution order, then the compound tasks in decomposition order).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from .. import ast
from ..ast import Decomposition, Plan, PlanStep, key
from .grounding import GroundModel, ground
from .limits import Limits

__all__ = ["ROOT", "GroundedWithInsertion", "finish_plan", "ground_with_all_actions"]

ROOT = "__tihtn_root"
NETWORK_METHOD = "__tihtn_network"
ANY_METHOD = "__tihtn_any"
INSERTION_TASK = "__tihtn_insertion"
INSERT_PREFIX = "__tihtn_insert_"


@dataclass(slots=True)
class GroundedWithInsertion:
    """A ground model whose actions are every relaxed-reachable ground action of the domain
    (``insertable``: the visible ones), searched from the original initial network."""

    model: GroundModel
    #: ids of the visible (non-hidden) actions, in model order: the candidates for insertion
    insertable: tuple[int, ...]


def augment(domain: ast.Domain, problem: ast.Problem) -> tuple[ast.Domain, ast.Problem]:
    """The rewritten domain and problem (see the module docstring)."""
    if problem.htn is None:
        from .grounding import GroundError

        raise GroundError("the problem has no :htn initial task network")
    insert_methods = tuple(
        ast.Method(
            name=INSERT_PREFIX + a.name,
            parameters=a.parameters,
            task=INSERTION_TASK,
            task_args=(),
            network=ast.TaskNetwork(
                (ast.Subtask(a.name, tuple(ast.Var(p.name) for p in a.parameters)),),
                ordered=True,
            ),
        )
        for a in domain.actions
    )
    root_methods = (
        ast.Method(
            name=NETWORK_METHOD,
            parameters=problem.htn.parameters,
            task=ROOT,
            task_args=(),
            network=problem.htn.network,
        ),
        ast.Method(
            name=ANY_METHOD,
            parameters=(),
            task=ROOT,
            task_args=(),
            network=ast.TaskNetwork((ast.Subtask(INSERTION_TASK),), ordered=True),
        ),
    )
    return with_root(domain, problem, (ast.Task(ROOT), ast.Task(INSERTION_TASK)),
                     (*root_methods, *insert_methods), ROOT)


def with_root(domain: ast.Domain, problem: ast.Problem, tasks: tuple[ast.Task, ...],
              methods: tuple[ast.Method, ...] | list[ast.Method], root: str,
              ) -> tuple[ast.Domain, ast.Problem]:
    """``domain`` with helper ``tasks`` and ``methods`` added, and ``problem`` with the one
    task ``root`` as its network (the rewriting behind insertion and explanation)."""
    d2 = replace(domain, tasks=(*domain.tasks, *tasks), methods=(*domain.methods, *methods))
    p2 = replace(problem, htn=ast.InitialNetwork(
        (), ast.TaskNetwork((ast.Subtask(root),), ordered=True)))
    return d2, p2


def ground_with_all_actions(
    domain: ast.Domain, problem: ast.Problem, *, deadline: float | None = None,
    limits: Limits | None = None,
) -> GroundedWithInsertion:
    """Ground with every reachable action kept (see the module docstring).  Raises what
    :func:`hddl.planner.grounding.ground` raises."""
    d2, p2 = augment(domain, problem)
    # no splitting: an inserted action may run between a method's precondition and its first
    # subtask, where a split method would check the rest of its precondition
    model = ground(d2, p2, deadline=deadline, limits=limits, split=False)
    # cut the insertion task off again: the search starts from the original network only.
    # The method stays in the list (ids are positions) but now decomposes the insertion task
    # itself, which is harmless: that task is unreachable and already costs one action.
    na = len(model.actions)
    for t in model.tasks:
        if t.name == ROOT:
            for mi in t.methods:
                m = model.methods[mi]
                if m.name == ANY_METHOD:
                    m.task = na + next(
                        j for j, u in enumerate(model.tasks) if u.name == INSERTION_TASK
                    )
                    model.tasks[m.task - na].methods.append(mi)
            t.methods = [mi for mi in t.methods if model.methods[mi].name != ANY_METHOD]
    insertable = tuple(i for i, a in enumerate(model.actions) if not a.hidden)
    model.stats["insertable_actions"] = len(insertable)
    return GroundedWithInsertion(model, insertable)


def is_helper_method(name: str) -> bool:
    """Methods of the rewriting, which callers leave out of method counts."""
    return name in (NETWORK_METHOD, ANY_METHOD) or name.startswith(INSERT_PREFIX)


def _expand(ids: Iterable[int], lines: dict[int, Decomposition], flat: set[str]) -> list[int]:
    """``ids`` with every line of a task in ``flat`` replaced by its children (recursively).
    A module function, not a closure: a recursive closure refers to itself, which the paused
    cyclic collector would not free."""
    out: list[int] = []
    for i in ids:
        d = lines.get(i)
        if d is not None and key(d.task) in flat:
            out.extend(_expand(d.children, lines, flat))
        else:
            out.append(i)
    return out


def finish_plan(
    plan: Plan,
    inserted_after: Sequence[int] = (),
    inserted: Sequence[tuple[str, tuple[str, ...]]] = (),
    flatten: Iterable[str] = (),
) -> tuple[Plan, tuple[int, ...]]:
    """The plan over the original problem, and the positions of the inserted steps.

    ``plan`` is :func:`hddl.planner.build_plan`'s plan of the hierarchy's ops (its steps in
    execution order); ``inserted[i]`` runs after ``inserted_after[i]`` of the hierarchy's steps
    (non-decreasing).  Decomposition lines of a task in ``flatten`` are removed and their
    children take their place (for the roots: in the line's child order).
    """
    flat = {key(n) for n in flatten} | {key(ROOT)}
    lines = {d.id: d for d in plan.decompositions}

    def expand(ids: Iterable[int]) -> list[int]:
        return _expand(ids, lines, flat)

    # execution order: hierarchy steps with the inserted ones spliced in
    order: list[tuple[str, int]] = []  # ("h", old step index) or ("i", insertion index)
    k = 0
    for j in range(len(plan.steps) + 1):
        while k < len(inserted) and inserted_after[k] == j:
            order.append(("i", k))
            k += 1
        if j < len(plan.steps):
            order.append(("h", j))
    new_id: dict[int, int] = {}
    steps: list[PlanStep] = []
    positions: list[int] = []
    for kind, j in order:
        pos = len(steps)
        if kind == "h":
            s = plan.steps[j]
            new_id[s.id] = pos
            steps.append(PlanStep(pos, s.name, s.args))
        else:
            name, args = inserted[j]
            positions.append(pos)
            steps.append(PlanStep(pos, name, args))
    kept = [d for d in plan.decompositions if key(d.task) not in flat]
    for d in kept:
        new_id[d.id] = len(new_id) + len(inserted)
    decs = tuple(
        Decomposition(new_id[d.id], d.task, d.args, d.method, tuple(new_id[c] for c in expand(d.children)))
        for d in kept
    )
    roots = tuple(new_id[r] for r in expand(plan.roots))
    return Plan(tuple(steps), roots, decs), tuple(positions)
