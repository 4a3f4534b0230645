"""The relaxed-composition heuristic (PANDA's rc2 FF) and the ordering-aware relaxed
progression that prunes dead partially ordered networks (hddl/planner/relaxed.py).

Verdicts and node counts run under node budgets (``timeout=None``), never a clock.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from hddl.planner import PlanStatus, plan
from hddl.planner.grounding import GroundModel, ground
from hddl.planner.heuristic import StateAware
from hddl.planner.relaxed import OrderedReachability, RelaxedComposition

FIX = Path(__file__).parent / "fixtures" / "planner"

SMALL = """(define (domain small) (:requirements :hierarchy)
  (:predicates (p) (q) (r))
  (:task t) (:task u) (:task v)
  (:method m1 :task (t) :ordered-subtasks (and (a) (b)))
  (:method m2 :task (t) :ordered-subtasks (and (c)))
  (:method mu :task (u) :ordered-subtasks (and (a)))
  (:method mv :task (v) :ordered-subtasks (and (d)))
  (:action a :effect (p))
  (:action b :precondition (p) :effect (q))
  (:action c :precondition (r) :effect (q))
  (:action d :precondition (q) :effect (r)))"""


def small(goal: str = "") -> GroundModel:
    d = hddl.parse_domain(SMALL)
    p = hddl.parse_problem(
        "(define (problem x) (:domain small) (:htn :ordered-subtasks (and (u) (t) (v)))"
        f" (:init) {goal})"
    )
    return ground(d, p)


def task_id(model: GroundModel, name: str, *args: str) -> int:
    for i, a in enumerate(model.actions):
        if a.name == name and a.args == args:
            return i
    for i, t in enumerate(model.tasks):
        if t.name == name and t.args == args:
            return len(model.actions) + i
    raise LookupError(name)


def test_rc_counts_actions_and_methods_of_the_cheapest_working_refinement() -> None:
    """t's method m2 has one subtask, but its action c needs r, which only d (in v's
    refinement, itself after q) adds: the relaxed plan for t goes through m1 — a, b and the
    method, 3.  The whole network: the top method, mu, a, m1, b, mv, d (a and b once)."""
    model = small()
    h = RelaxedComposition(model)
    t, u, v = (task_id(model, n) for n in "tuv")
    assert h(model.init, [t]) == 3.0
    assert h(model.init, [u, t, v]) == 6.0
    assert h(model.init, [model.top]) == 7.0
    # reached(a) is still asked for by m1 when p already holds: the composition counts what
    # the hierarchy still has to do, not only what the state lacks
    assert h(model.init | 1 << model.facts.index("(p)"), [t]) == 3.0


def test_rc_uses_only_the_refinements_of_the_network() -> None:
    """c needs r: alone, or with v (whose d needs q, which only b or c add), nothing in the
    network's refinements achieves it; with t, b does."""
    model = small()
    h = RelaxedComposition(model)
    c, t, v = task_id(model, "c"), task_id(model, "t"), task_id(model, "v")
    assert h(model.init, [c]) == float("inf")
    assert h(model.init, [c, v]) == float("inf")
    assert h(model.init, [c, v, t]) < float("inf")


def test_rc_charges_every_further_occurrence_of_a_task() -> None:
    """The relaxation asks for reached(t) once however often t occurs; the estimate adds the
    least number of actions of each further occurrence, so a growing network of copies does
    not look free (without it a recursion that copies tasks, as PCP's does, grew the network
    without bound under best-first search)."""
    model = small()
    h = RelaxedComposition(model)
    u = task_id(model, "u")
    one = h(model.init, [u])
    assert one == 2.0  # a and mu
    assert h(model.init, [u, u]) == one + 1
    assert h(model.init, [u, u, u]) == one + 2


def test_rc_goal_facts_count() -> None:
    model = small("(:goal (r))")
    h = RelaxedComposition(model)
    t, u, v = (task_id(model, n) for n in "tuv")
    # r needs d, in v's refinement only
    assert h(model.init, [u, t]) == float("inf")
    assert RelaxedComposition(small())(model.init, [u, t]) == 4.0
    assert h(model.init, [u, t, v]) == 6.0


def fetch(problem: str = "fetch") -> tuple[hddl.Domain, hddl.Problem]:
    return hddl.parse_domain(FIX / "fetch-domain.hddl"), hddl.parse_problem(FIX / f"{problem}.hddl")


def test_ordered_progression_proves_what_the_unordered_relaxations_cannot() -> None:
    """The rover is at w2; the network waits for m-stay's precondition (at w3), then takes
    the sample and goes back to base.  Only the way back moves the rover, and it comes after:
    the network is dead.  Both unordered relaxations see the way back's moves (m-far may go
    from w2 through w3) and call it alive; the ordered relaxed progression proves it dead —
    and without the ordering it is alive for it too."""
    d, p = fetch()
    model = ground(d, p)
    at = model.facts.index
    w2 = (model.init & ~(1 << at("(at base)"))) | 1 << at("(at w2)")
    stay = task_id(model, "__method_precondition_m-stay", "w3")
    take = task_id(model, "take", "w3")
    home = task_id(model, "goto", "base")
    tasks = {0: stay, 1: take, 2: home}
    ordered = {0: frozenset(), 1: frozenset({0}), 2: frozenset({0, 1})}
    assert StateAware(model)(w2, list(tasks.values())) < float("inf")
    assert RelaxedComposition(model)(w2, list(tasks.values())) < float("inf")
    dead = OrderedReachability(model)
    assert dead.dead(w2, tasks, ordered)
    unordered = {0: frozenset(), 1: frozenset({0}), 2: frozenset()}
    assert not dead.dead(w2, tasks, unordered)
    # the same chain from a state where the rover is at w3 can be finished
    w3 = (model.init & ~(1 << at("(at base)"))) | 1 << at("(at w3)")
    assert not dead.dead(w3, tasks, ordered)


def test_ordered_progression_uses_what_earlier_compound_tasks_can_do() -> None:
    """An unordered goto(w3) before nothing: its moves can bring the rover to w3 for the
    waiting precondition, so that network is alive."""
    d, p = fetch()
    model = ground(d, p)
    stay = task_id(model, "__method_precondition_m-stay", "w3")
    there = task_id(model, "goto", "w3")
    tasks = {0: there, 1: stay}
    assert not OrderedReachability(model).dead(model.init, tasks, {0: frozenset(), 1: frozenset({0})})
    assert OrderedReachability(model).dead(model.init, tasks, {0: frozenset({1}), 1: frozenset()})


@pytest.mark.parametrize(("search", "nodes"), [("gbfs", 200), ("gbfs-rc", 120)])
def test_fetch_within_node_budget(search: str, nodes: int) -> None:
    """Seven unordered fetches along a line: the pruning halves best-first search (gbfs took
    376 expansions before it, 142 after; gbfs-rc 204 without it, 91 with it)."""
    d, p = fetch("fetch-seven")
    r = plan(d, p, timeout=None, max_nodes=nodes, search=search)
    assert r.status is PlanStatus.SOLVED, r.message
    assert r.plan is not None and hddl.verify(d, p, r.plan).ok


def test_fetch_auto_solves_and_verifies() -> None:
    d, p = fetch("fetch-seven")
    r = plan(d, p, timeout=None, max_nodes=BUDGET)
    assert r.status is PlanStatus.SOLVED, r.message
    assert r.plan is not None and hddl.verify(d, p, r.plan).ok


@pytest.mark.corpus
@pytest.mark.parametrize(
    ("folder", "problem", "nodes"),
    [
        # 0.4-0.6 M expansions in 60 CPU seconds without a plan before (gbfs and dfs)
        ("partial-order/Rover", "pfile05.hddl", 300),
        # 3.2 M expansions in 60 CPU seconds without a plan before
        ("total-order/AssemblyHierarchical", "genericLinearProblem_depth06.hddl", 300),
    ],
)
def test_ipc_problems_rc_solves_within_budget(
    corpora: Path, folder: str, problem: str, nodes: int
) -> None:
    base = corpora / "ipc2020" / folder
    d = hddl.parse_domain(base / "domain.hddl")
    p = hddl.parse_problem(base / problem)
    r = plan(d, p, timeout=None, max_nodes=nodes, search="gbfs-rc")
    assert r.status is PlanStatus.SOLVED, r.message
    assert r.plan is not None and hddl.verify(d, p, r.plan).ok


LOCK = """(define (domain lock) (:requirements :hierarchy :negative-preconditions)
  (:predicates (locked) (inside))
  (:task enter) (:task open)
  (:method m-enter :task (enter) :ordered-subtasks (and (go)))
  (:method m-open :task (open) :ordered-subtasks (and (unlock)))
  (:action go :precondition (not (locked)) :effect (inside))
  (:action unlock :effect (not (locked))))"""


def test_ordered_progression_sees_a_fact_that_nothing_before_can_delete() -> None:
    """go needs (locked) false; it is true, and only unlock deletes it.  With unlock ordered
    after go the network is dead (nothing able to run first deletes the fact); unordered, or
    with unlock first, it is alive.  The unordered relaxations ignore negative preconditions
    and cannot tell."""
    d = hddl.parse_domain(LOCK)
    p = hddl.parse_problem(
        "(define (problem x) (:domain lock) (:htn :subtasks (and (open) (enter))) (:init (locked)))"
    )
    model = ground(d, p)
    go, unlock = task_id(model, "go"), task_id(model, "unlock")
    tasks = {0: go, 1: unlock}
    dead = OrderedReachability(model)
    assert RelaxedComposition(model)(model.init, [go, unlock]) < float("inf")
    assert dead.dead(model.init, tasks, {0: frozenset(), 1: frozenset({0})})
    assert not dead.dead(model.init, tasks, {0: frozenset(), 1: frozenset()})
    assert not dead.dead(model.init, tasks, {0: frozenset({1}), 1: frozenset()})
    # a compound task able to run first counts with every fact its refinements may delete
    opener = task_id(model, "open")
    assert not dead.dead(model.init, {0: go, 1: opener}, {0: frozenset(), 1: frozenset()})
    assert dead.dead(model.init, {0: go, 1: opener}, {0: frozenset(), 1: frozenset({0})})


class _WideEverywhere(RelaxedComposition):
    """Every fact's consumers go through the numpy filter of restricted explorations, as on a
    big model."""

    WIDE = 0
    NUMPY_FROM = 0


def _cases(model: GroundModel) -> list[tuple[int, list[int]]]:
    """States (the initial one and seeded random sets of facts) with networks (each compound
    task alone, pairs, one with a repeated task)."""
    import random

    rng = random.Random(7)
    na = len(model.actions)
    compound = list(range(na, na + len(model.tasks)))
    states = [model.init] + [
        sum(1 << f for f in range(len(model.facts)) if rng.random() < 0.4) for _ in range(6)
    ]
    nets = [[t] for t in compound] + [rng.sample(compound, 2) for _ in range(8)]
    nets.append([compound[0], compound[0], compound[-1]])
    return [(s, n) for s in states for n in nets]


def test_rc_early_stop_and_numpy_filter_keep_the_values_of_the_full_exploration() -> None:
    """The exploration stops once the goal facts are settled (and resumes for later calls),
    restricted consumers may be filtered by numpy: the estimates stay those of a full
    exploration, and the early stop really settles fewer facts."""
    d, p = fetch("fetch-seven")
    model = ground(d, p)
    fast, wide = RelaxedComposition(model), _WideEverywhere(model)
    assert fast.restrict and wide.wide and len(wide.wide) == sum(1 for c in wide.consumers if c)
    fewer = 0
    for state, tasks in _cases(model):
        full = RelaxedComposition(model)
        r = 0
        for t in set(tasks):
            r |= full.reach[t]
        full.explore(state, r)  # no targets: runs to the end
        expected = full(state, tasks)
        assert fast(state, tasks) == expected, (state, tasks)
        assert wide(state, tasks) == expected, (state, tasks)
        settled = sum(fast._cache[(state, r)].done)
        everything = sum(full._cache[(state, r)].done)
        assert settled <= everything
        fewer += settled < everything
    assert fewer > 0


def test_rc_operator_mask_is_the_bitset() -> None:
    d, p = fetch("fetch-seven")
    model = ground(d, p)
    small, big = RelaxedComposition(model), _WideEverywhere(model)
    assert small._np is None and not small.wide  # a small model never needs numpy
    for t in range(len(model.actions), len(model.actions) + len(model.tasks)):
        r = small.reach[t]
        expected = [o for o in range(len(small.pres)) if r >> o & 1]
        allowed, mask = small._allow(r)
        assert [o for o in range(len(small.pres)) if allowed[o]] == expected and mask is None
        allowed, mask = big._allow(r)
        assert [o for o in range(len(big.pres)) if allowed[o]] == expected
        assert mask is not None and mask.tolist() == [bool(b) for b in allowed]
