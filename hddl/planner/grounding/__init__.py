"""Reachability-pruned grounding of an HDDL domain and problem into integer form.

The grounder turns the lifted AST into a :class:`GroundModel` the search works on, in passes
(one module each):

* :mod:`.core` — objects and types interned to integers, hash-indexed relations and the join;
  predicates that no action changes are *static*: evaluated while grounding, never state bits;
* :mod:`.reachability` — actions joined against the facts reachable in the delete relaxation,
  to a fixpoint;
* :mod:`.actions` — an action is instantiated on demand, its full precondition simplified
  against the static facts (:mod:`.formulas`: equality, negation, ``forall``/``exists``
  expanded, disjunction and implication kept as small formula trees);
* :mod:`.split` — in totally ordered models, a method's local choice (variables only its
  precondition and first subtask use) becomes the method of a task of its own, so instances
  add up instead of multiplying; joined back after grounding where that costs nothing, and
  grounded unsplit again when splitting does not halve the methods;
* :mod:`.methods` — methods bottom-up by a join over the ground instances of their subtasks and
  their positive preconditions, iterated to a fixpoint over the compound tasks and cut to
  what the initial network reaches (top-down from the initial network when that explodes, and
  bottom-up again with the whole budget when both do; a join stops at its stage's budget);
  the initial network is the single method of an artificial top task; a method precondition
  becomes a hidden leading primitive;
* :mod:`.build` — the ground model with ids, initial state and goal;
* :mod:`.pruning` — top-down reachability, relaxed reachability of the ground actions and
  bottom-up removal of unrefinable tasks, to a fixpoint.

Every loop that can run long counts a step of the run's :class:`~hddl.planner.limits.Limits`,
so grounding stops at the deadline (:class:`GroundTimeout`) and at the memory limit
(:class:`GroundMemout`) in every pass.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (p))
...   (:task t) (:method m :parameters () :task (t) :ordered-subtasks (a))
...   (:action a :parameters () :precondition () :effect (p)))''')
>>> p = hddl.parse_problem('(define (problem q) (:domain d) (:htn :subtasks (t)) (:init))')
>>> g = ground(d, p)
>>> [a.name for a in g.actions], [t.name for t in g.tasks]
(['a'], ['__top', 't'])
"""

from __future__ import annotations

import time

from ... import ast
from ..limits import INF, Limits, Stop
from .actions import Actions
from .build import build_model
from .core import _Grounder
from .formulas import _Instantiator
from .methods import ground_methods, lift_methods
from .model import (
    GF,
    PREC_PREFIX,
    TOP_NAME,
    GroundAction,
    GroundError,
    GroundMemout,
    GroundMethod,
    GroundModel,
    GroundTask,
    GroundTimeout,
    Structure,
    eval_formula,
)
from .pruning import _prune
from .reachability import lift_actions, reachable
from .split import PART_PREFIX, inline, is_part

__all__ = [
    "GF",
    "PART_PREFIX",
    "PREC_PREFIX",
    "TOP_NAME",
    "GroundAction",
    "GroundError",
    "GroundMemout",
    "GroundMethod",
    "GroundModel",
    "GroundTask",
    "GroundTimeout",
    "Structure",
    "eval_formula",
    "ground",
    "is_part",
]


def ground(
    domain: ast.Domain,
    problem: ast.Problem,
    *,
    deadline: float | None = None,
    max_methods: int = 2_000_000,
    bottom_up_limit: int = 100_000,
    top_down_limit: int = 300_000,
    limits: Limits | None = None,
    split: bool = True,
) -> GroundModel:
    """Ground ``problem`` over ``domain`` with reachability pruning.

    Methods are grounded bottom-up (from the action instances upwards) and cut to what the
    initial network reaches; when that produces more than ``bottom_up_limit`` methods (a task
    with many parameters, only a few instances of which the initial network needs), top-down
    instead (from the initial network's tasks downwards); when that produces more than
    ``top_down_limit`` (variables only compound subtasks bind, enumerated over their types),
    bottom-up again, up to ``max_methods``.
    Raises :class:`GroundError` on input the planner cannot handle (or beyond ``max_methods``
    methods), :class:`GroundTimeout` when ``deadline`` (a ``time.monotonic()`` value) passes and
    :class:`GroundMemout` when the memory limit of ``limits`` is exceeded (``limits``, shared
    with the search, takes the place of ``deadline``).  ``split`` grounds the local choices
    of methods apart (:mod:`.split`; only where every network is totally ordered; off for
    task insertion, where actions may run between a method's precondition and its first
    subtask).
    """
    if limits is None:
        limits = Limits(deadline if deadline is not None else INF)
    try:
        return _ground(
            domain, problem, limits, max_methods, bottom_up_limit, top_down_limit, split
        )
    except Stop as stop:
        if stop.outcome == "memout":
            raise GroundMemout from None
        raise GroundTimeout from None


def _ground(
    domain: ast.Domain,
    problem: ast.Problem,
    limits: Limits,
    max_methods: int,
    bottom_up_limit: int,
    top_down_limit: int,
    split: bool,
) -> GroundModel:
    t0 = time.monotonic()
    if problem.htn is None:
        raise GroundError("the problem has no :htn initial task network")
    limits.check()
    g = _Grounder(domain, problem, limits)
    lifted = lift_actions(g, domain)
    facts, bindings = reachable(g, lifted)
    t_reach = time.monotonic()
    limits.check()
    limits.check_memory()

    def methods_stage(
        split: bool, first_stage: int
    ) -> tuple[GroundModel, int, int, str, int, float, float]:
        inst = _Instantiator(g, facts)
        acts = Actions(g, inst, lifted, bindings)
        t_actions = time.monotonic()
        limits.check()
        lms, total_order, placed = lift_methods(g, inst, domain, problem, split)
        raw_methods, mode, stage = ground_methods(
            g, lms, facts, acts.relations, max_methods, bottom_up_limit, top_down_limit,
            first_stage,
        )
        n_raw = len(raw_methods)
        raw_methods = inline(lms, placed, raw_methods)
        t_methods = time.monotonic()
        limits.check()
        limits.check_memory()
        model = build_model(g, inst, acts, lms, raw_methods, problem, total_order)
        return _prune(model, limits), len(placed), n_raw, mode, stage, t_actions, t_methods

    model, n_split, n_raw, mode, stage, t_actions, t_methods = methods_stage(split, 0)
    t_split = 0.0
    if n_split and not _split_pays(model):
        # joined back, the part tasks would not double the methods: the unsplit grounding is
        # ground instead, the model (numbering included) of a grounder that never splits
        del model  # not two models in memory at once
        for k in [k for k in g.tasks if is_part(k)]:
            del g.tasks[k]
        t_split = time.monotonic() - t_reach
        t_reach += t_split
        # a stage the split grounding outgrew, the unsplit one (whose instances are the
        # products of the split ones) would most likely outgrow too: its budget is not spent
        # again (the stages give the same model after pruning; only the numbering may differ)
        model, n_split, n_raw, mode, stage, t_actions, t_methods = methods_stage(False, stage)
    t_end = time.monotonic()
    model.stats.update(
        {
            "time_reachability": t_reach - t_split - t0,
            # a split grounding that saved nothing, before the unsplit one
            "time_split_discarded": t_split,
            "time_actions": t_actions - t_reach,
            "time_methods": t_methods - t_actions,
            "time_prune": t_end - t_methods,
            "lifted_action_bindings": sum(len(b) for b in bindings),
            "raw_methods": n_raw,
            "split_methods": n_split,
            "method_grounding": mode,
        }
    )
    return model


def _split_pays(model: GroundModel) -> bool:
    """Whether splitting at least halves the methods of the pruned model: a part task instance
    with ``k`` methods and ``u`` users costs ``u + k`` methods split and ``u * k`` joined back.
    A smaller saving is not worth it: the split model's methods come in another order, which
    the searches break ties by (a learned domain's depth-first search then found a 510-step
    plan instead of a 20-step one)."""
    na = len(model.actions)
    users = [0] * len(model.tasks)
    for m in model.methods:
        for s in m.subtasks:
            if s >= na:
                users[s - na] += 1
    gain = sum(
        users[i] * len(t.methods) - users[i] - len(t.methods)
        for i, t in enumerate(model.tasks)
        if is_part(t.name)
    )
    return gain >= len(model.methods)
