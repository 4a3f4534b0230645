"""Achieve-goals wrapper problems: lazy tabled expansion, orbit search under the goal's own
renamings (complete), and the wrapper stress cases of ``benchmarks/wrapper_stress.py`` decided
within node budgets (issue 18)."""

from __future__ import annotations

import sys
from pathlib import Path
from types import ModuleType

import pytest
from budgets import BUDGET
from hypothesis import given, settings
from hypothesis import strategies as st
from pairs_domain import pairs

import hddl
from hddl.planner import PlanStatus, plan
from hddl.planner.grounding import ground
from hddl.planner.heuristic import min_actions
from hddl.planner.search import Limits, Outcome, _orbit, _run, _symmetry
from hddl.planner.symmetry import Symmetry
from hddl.planner.tabled import _adds, _by_relevance, tabled_search

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def model_of(d: hddl.Domain, p: hddl.Problem):  # type: ignore[no-untyped-def]
    return ground(d, p)  # no deadline: the verdicts must not depend on the machine


def test_goal_renamings_decide_what_all_renamings_cannot() -> None:
    """A three-block tower cannot be built, but one stands from the start as a renaming of the
    goal: orbit search under all renamings proves nothing; under the renamings that keep the
    goal (d and e are interchangeable) it exhausts the classes and proves the goal out of
    reach."""
    blocks = ["a", "b", "c", "d", "e"]
    d, p = pairs(blocks, [["a", "b", "c"], ["d"], ["e"]], "(on a b) (on b c)")
    model = model_of(d, p)
    h = min_actions(model)
    full = Symmetry(model)
    assert _run(tabled_search(model, Limits(max_nodes=BUDGET), h, full)).outcome == Outcome.BOUNDED
    exact = _symmetry(model, fix_goal=True)
    assert exact is not None and exact.exact and not exact.goal_orbit(model.init)
    assert _run(_orbit(model, Limits(max_nodes=BUDGET), h, full)).outcome == Outcome.UNSOLVABLE
    r = plan(d, p, timeout=None, max_nodes=BUDGET, search="orbit")
    assert r.status is PlanStatus.UNSOLVABLE, r.message
    assert plan(d, p, timeout=None, max_nodes=BUDGET).status is PlanStatus.UNSOLVABLE


def test_goal_renamings_keep_the_goal() -> None:
    blocks = ["a", "b", "c", "d"]
    d, p = pairs(blocks, [["a"], ["b"], ["c"], ["d"]], "(on a b)")
    model = model_of(d, p)
    bit = {name: i for i, name in enumerate(model.facts)}

    def state(*facts: str) -> int:
        return sum(1 << bit[f] for f in facts)

    rest = ("(on-table c)", "(clear c)", "(on-table d)", "(clear d)")
    ab = state("(on a b)", "(on-table b)", "(clear a)", *rest)
    ba = state("(on b a)", "(on-table a)", "(clear b)", *rest)
    cd = state("(on c d)", "(on-table d)", "(clear c)", "(on-table a)", "(clear a)", "(on-table b)", "(clear b)")
    dc = state("(on d c)", "(on-table c)", "(clear d)", "(on-table a)", "(clear a)", "(on-table b)", "(clear b)")
    net = (model.top,)
    full, exact = Symmetry(model), Symmetry(model, fix_goal=True)
    assert full.code(ab, net) == full.code(ba, net)  # a renaming, but it moves the goal
    assert exact.code(ab, net) != exact.code(ba, net)
    assert exact.code(cd, net) == exact.code(dc, net)  # swapping c and d keeps (on a b)
    assert not exact.trivial


def test_goal_renamings_need_a_conjunction_of_literals() -> None:
    d, p = pairs(["a", "b"], [["a"], ["b"]], "(or (on a b) (on b a))")
    model = model_of(d, p)
    with pytest.raises(ValueError, match="conjunction"):
        Symmetry(model, fix_goal=True)
    assert _symmetry(model, fix_goal=True) is None


BLOCKS = ("a", "b", "c", "d", "e")
towers_st = st.permutations(BLOCKS).flatmap(
    lambda order: st.lists(st.integers(1, 3), min_size=1, max_size=5).map(lambda sizes: _cut(list(order), sizes))
)


def _cut(order: list[str], sizes: list[int]) -> list[list[str]]:
    out: list[list[str]] = []
    i = 0
    for n in sizes:
        if i >= len(order):
            break
        out.append(order[i : i + n])
        i += n
    if i < len(order):
        out.append(order[i:])
    return out


goal_atom = st.one_of(
    st.tuples(st.sampled_from(BLOCKS), st.sampled_from(BLOCKS)).filter(lambda t: t[0] != t[1])
    .map(lambda t: f"(on {t[0]} {t[1]})"),
    st.sampled_from(BLOCKS).map(lambda b: f"(on-table {b})"),
    st.sampled_from(BLOCKS).map(lambda b: f"(not (clear {b}))"),
)


@settings(max_examples=25, deadline=None)
@given(towers=towers_st, goal=st.lists(goal_atom, min_size=1, max_size=3, unique=True))
def test_orbit_search_under_goal_renamings_is_complete(towers: list[list[str]], goal: list[str]) -> None:
    """The exact orbit search (and the orbit search, which ends with it) gives the verdict of
    tabled search without symmetry (itself checked against plain progression in
    test_planner_tabled.py), and its plans verify."""
    d, p = pairs(list(BLOCKS), towers, " ".join(goal))
    reference = plan(d, p, timeout=None, max_nodes=BUDGET, search="tabled")
    assert reference.status in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE)
    model = model_of(d, p)
    exact = Symmetry(model, fix_goal=True)
    r = _run(tabled_search(model, Limits(max_nodes=BUDGET), min_actions(model), exact))
    assert r.outcome == (Outcome.SOLVED if reference.status is PlanStatus.SOLVED else Outcome.UNSOLVABLE)
    orbit = plan(d, p, timeout=None, max_nodes=BUDGET, search="orbit")
    if orbit.status is PlanStatus.TIMEOUT:
        # it gives up only when a renaming of the goal is reachable and none keeps the goal
        assert exact.trivial and "no renaming keeps the goal" in orbit.message
    else:
        assert orbit.status is reference.status, orbit.message
    if orbit.plan is not None:
        assert hddl.verify(d, p, orbit.plan).ok


def test_relevance_only_reorders_methods() -> None:
    d, p = pairs(["a", "b", "c"], [["a", "b"], ["c"]], "(on c a)")
    model = model_of(d, p)
    adds = _adds(model)
    top_methods = [(mi, model.methods[mi].subtasks) for mi in range(len(model.methods))
                   if model.methods[mi].task != model.top]
    ordered = _by_relevance(top_methods, adds, model.goal_pos & ~model.init)
    assert sorted(ordered) == sorted(top_methods)
    # a method whose folded part can add the unmet goal fact comes before every one that cannot
    rel = [bool(sum(adds[u] for u in subs[:-1]) & model.goal_pos) for _, subs in ordered]
    assert rel == sorted(rel, reverse=True)


# ------------------------------------------------------------------------------------------
# the stress cases of benchmarks/wrapper_stress.py


@pytest.fixture
def stress(corpora: Path, monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    monkeypatch.setenv("HDDL_CORPORA", str(corpora))
    monkeypatch.syspath_prepend(str(BENCH))
    sys.modules.pop("wrapper_stress", None)
    import wrapper_stress

    return wrapper_stress


CLAUDE = "blocksworld_null_claude_noTask_noExample.hddl"


@pytest.mark.corpus
def test_stress_domains_have_the_roots_asked_for(stress: ModuleType, corpora: Path) -> None:
    from hddl.roots import root_tasks

    domain = hddl.parse_domain(corpora / "vision2htn" / "outputs-sample" / CLAUDE)
    for k in (5, 6, 8):
        variant = stress.stress_domain(domain, k, 18)
        roots = [t.name for t in root_tasks(variant)]
        assert len(roots) == k and roots[:2] == ["root_build_tower_3", "root_build_tower_4"]
        assert not hddl.validate(variant).errors
        assert stress.stress_domain(domain, k, 18) == variant  # seeded: the same every time
    names = [n for n, _ in stress.problems(corpora / "vision2htn", 18)]
    assert names[:4] == ["hard/2_6", "hard/2_7", "hard/hard_3", "hard/hard_4"]


STRESS = [
    (5, "hard/hard_4", PlanStatus.SOLVED),
    (8, "hard/hard_4", PlanStatus.SOLVED),
]


@pytest.mark.corpus
@pytest.mark.parametrize(("k", "problem", "expected"), STRESS, ids=[f"k{k}-{p}" for k, p, _ in STRESS])
def test_stress_cases_are_decided_within_a_node_budget(
        stress: ModuleType, corpora: Path, k: int, problem: str, expected: PlanStatus) -> None:
    job = {"domain": str(corpora / "vision2htn" / "outputs-sample" / CLAUDE), "roots": k,
           "problem": problem, "seed": 18}
    d, p = stress.build(job)
    r = plan(d, p, timeout=None, max_nodes=150_000)
    assert r.status is expected, r.message
    if r.plan is not None:
        assert hddl.verify(d, p, r.plan).ok


def test_symmetric_root_instances_are_folded_once() -> None:
    """In a row of four single blocks every pair(x, y) instance is a renaming of pair(a, b):
    orbit search folds one; the renamings that keep the goal (on a b) leave more; a tower
    that tells the blocks apart leaves all."""
    from hddl.planner.search import _TO

    d, p = pairs(list(BLOCKS[:4]), [["a"], ["b"], ["c"], ["d"]], "(on a b)")
    model = model_of(d, p)
    rep = _TO(model, min_actions(model))
    start = rep.initial(model.init, [])
    assert start is not None
    state, top = start
    net = rep.order[top[0] - len(model.actions)][0][1]  # the problem's network: (achieve-goals)
    methods = rep.order[net[0] - len(model.actions)]

    def names(ms: object) -> list[str]:
        return sorted(model.methods[mi].name for mi, _ in ms)  # type: ignore[attr-defined]

    full = Symmetry(model).distinct_methods(model, state, net, methods)
    assert len(methods) > len(full)
    assert names(full) == sorted(set(names(methods)))  # one instance per lifted method
    exact = Symmetry(model, fix_goal=True).distinct_methods(model, state, net, methods)
    assert len(full) < len(exact) < len(methods)
    bit = {name: i for i, name in enumerate(model.facts)}
    tower = sum(1 << bit[f] for f in ("(on-table a)", "(on b a)", "(on c b)", "(on d c)", "(clear d)"))
    assert Symmetry(model).distinct_methods(model, tower, net, methods) is methods


SEQ_DOMAIN = """(define (domain seqs) (:requirements :typing :hierarchy)
  (:types block other)
  (:predicates (up ?b - block) (seen ?o - other))
  (:task root_raise :parameters (?b - block))
  (:task root_see :parameters (?o - other))
  (:task root_both :parameters (?b - block ?o - other))
  (:task root_loose :parameters (?b - block ?c - block))
  (:task root_wide :parameters (?x - object))
  (:method raise :parameters (?b - block) :task (root_raise ?b) :ordered-subtasks (lift ?b))
  (:method see :parameters (?o - other) :task (root_see ?o) :ordered-subtasks (look ?o))
  (:method both :parameters (?b - block ?o - other) :task (root_both ?b ?o)
    :ordered-subtasks (and (root_raise ?b) (root_see ?o)))
  (:method loose :parameters (?b - block ?c - block) :task (root_loose ?b ?c)
    :subtasks (and (root_raise ?b) (root_raise ?c)))
  (:method wide :parameters (?x - object) :task (root_wide ?x)
    :ordered-subtasks (root_raise ?x))
  (:action lift :parameters (?b - block) :effect (up ?b))
  (:action look :parameters (?o - other) :effect (seen ?o)))"""


def test_sequence_roots_get_no_wrapper_method() -> None:
    """root_both is a totally ordered sequence of roots: the wrapper reaches what it reaches
    through root_raise and root_see, so it gets no wrapper method; root_loose (unordered) and
    root_wide (an argument wider than the sub-root's parameter) keep theirs."""
    from hddl.goals import goal_domain

    d = hddl.parse_domain(SEQ_DOMAIN)
    wrapped = {m.name for m in goal_domain(d).methods}
    assert "m-achieve-goals-root_both" not in wrapped
    assert {"m-achieve-goals-root_raise", "m-achieve-goals-root_see", "m-achieve-goals-root_loose",
            "m-achieve-goals-root_wide"} <= wrapped
    pddl = ("(define (problem q) (:domain seqs) (:objects b1 b2 - block o1 - other) (:init)"
            " (:goal (and (up b1) (up b2) (seen o1))))")
    gd, gp = hddl.goal_domain_and_problem(d, pddl)
    r = plan(gd, gp, timeout=None, max_nodes=BUDGET)
    assert r.status is PlanStatus.SOLVED and r.plan is not None and hddl.verify(gd, gp, r.plan).ok
