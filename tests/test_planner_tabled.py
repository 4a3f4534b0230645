"""Tabled progression and orbit search: agreement with plain progression, sound symmetry."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from budgets import BUDGET
from hypothesis import given, settings
from hypothesis import strategies as st
from pairs_domain import pairs

import hddl
from hddl.planner import PlanStatus, plan
from hddl.planner.grounding import ground
from hddl.planner.heuristic import min_actions
from hddl.planner.search import _TO, Limits, Outcome, _run
from hddl.planner.symmetry import Symmetry
from hddl.planner.tabled import Tables, tabled_search

FIX = Path(__file__).parent / "fixtures" / "planner"
BLOCKS = ("a", "b", "c", "d")


def model_of(d: hddl.Domain, p: hddl.Problem):  # type: ignore[no-untyped-def]
    return ground(d, p)


towers_st = st.permutations(BLOCKS).flatmap(
    lambda order: st.lists(st.integers(1, 3), min_size=1, max_size=4).map(
        lambda sizes: _cut(list(order), sizes)
    )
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
    st.tuples(st.sampled_from(BLOCKS), st.sampled_from(BLOCKS))
    .filter(lambda t: t[0] != t[1])
    .map(lambda t: f"(on {t[0]} {t[1]})"),
    st.sampled_from(BLOCKS).map(lambda b: f"(on-table {b})"),
    st.sampled_from(BLOCKS).map(lambda b: f"(not (clear {b}))"),
)


@settings(max_examples=40, deadline=None)
@given(towers=towers_st, goal=st.lists(goal_atom, min_size=1, max_size=4, unique=True))
def test_tabled_and_orbit_agree_with_progression(towers: list[list[str]], goal: list[str]) -> None:
    d, p = pairs(list(BLOCKS), towers, " ".join(goal))
    reference = plan(d, p, timeout=None, max_nodes=BUDGET, search="dfs")
    assert reference.status in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE)
    tabled = plan(d, p, timeout=None, max_nodes=BUDGET, search="tabled")
    assert tabled.status is reference.status
    if tabled.plan is not None:
        assert hddl.verify(d, p, tabled.plan).ok
    model = model_of(d, p)
    sym = Symmetry(model)
    assert not sym.trivial
    r = _run(tabled_search(model, Limits(max_nodes=BUDGET), min_actions(model), sym))
    if r.outcome == Outcome.UNSOLVABLE:
        assert reference.status is PlanStatus.UNSOLVABLE
    else:
        assert r.outcome in (Outcome.SOLVED, Outcome.BOUNDED)


def test_orbit_search_proves_tall_towers_unreachable() -> None:
    d, p = pairs(list(BLOCKS), [["a"], ["b"], ["c"], ["d"]], "(on a b) (on b c)")
    model = model_of(d, p)
    r = _run(tabled_search(model, Limits(max_nodes=BUDGET), min_actions(model), Symmetry(model)))
    assert r.outcome == Outcome.UNSOLVABLE
    assert plan(d, p, timeout=None, max_nodes=BUDGET).status is PlanStatus.UNSOLVABLE


def test_orbit_search_gives_up_when_a_renamed_goal_is_reachable() -> None:
    # a new three-block tower is out of reach, but its renaming c/b/a stands from the start
    d, p = pairs(list(BLOCKS), [["a", "b", "c"], ["d"]], "(on a b) (on b c)")
    model = model_of(d, p)
    r = _run(tabled_search(model, Limits(max_nodes=BUDGET), min_actions(model), Symmetry(model)))
    assert r.outcome == Outcome.BOUNDED
    assert plan(d, p, timeout=None, max_nodes=BUDGET, search="dfs").status is PlanStatus.UNSOLVABLE
    assert plan(d, p, timeout=None, max_nodes=BUDGET).status is PlanStatus.UNSOLVABLE


def test_codes_identify_renamings_only() -> None:
    d, p = pairs(list(BLOCKS), [["a", "b"], ["c"], ["d"]], "(on a b)")
    model = model_of(d, p)
    sym = Symmetry(model)
    bit = {name: i for i, name in enumerate(model.facts)}

    def state(*facts: str) -> int:
        return sum(1 << bit[f] for f in facts)

    ab = state("(on b a)", "(on-table a)", "(clear b)", "(on-table c)", "(clear c)", "(on-table d)", "(clear d)")
    cd = state("(on d c)", "(on-table c)", "(clear d)", "(on-table a)", "(clear a)", "(on-table b)", "(clear b)")
    flat = state(*(f"(on-table {x})" for x in BLOCKS), *(f"(clear {x})" for x in BLOCKS))
    net = (model.top,)
    assert sym.code(ab, net) == sym.code(cd, net)
    assert sym.code(ab, net) != sym.code(flat, net)
    # the goal (on a b) has the renaming (on b a) in ab, and none in the flat state
    assert sym.goal_orbit(ab) and not sym.goal_orbit(flat)


def test_constants_are_never_renamed() -> None:
    text = (FIX / "pairs-domain.hddl").read_text().replace(
        "(:types block)", "(:types block) (:constants a - block)"
    )
    domain = hddl.parse_domain(text)
    pddl = (
        "(define (problem q) (:domain pairs) (:objects b c - block)"
        " (:init (on-table a) (clear a) (on-table b) (clear b) (on-table c) (clear c))"
        " (:goal (on a b)))"
    )
    d, p = hddl.goal_domain_and_problem(domain, pddl, roots="marked")
    model = model_of(d, p)
    sym = Symmetry(model)
    bit = {name: i for i, name in enumerate(model.facts)}
    base = ["(on-table a)", "(clear a)", "(on-table b)", "(clear b)", "(on-table c)", "(clear c)"]

    def stacked(top: str, below: str) -> int:
        facts = [f for f in base if f not in (f"(on-table {top})", f"(clear {below})")]
        return sum(1 << bit[f] for f in [*facts, f"(on {top} {below})"])

    net = (model.top,)
    assert sym.code(stacked("b", "c"), net) == sym.code(stacked("c", "b"), net)
    assert sym.code(stacked("a", "b"), net) != sym.code(stacked("b", "a"), net)
    assert sym.code(stacked("a", "b"), net) == sym.code(stacked("a", "c"), net)
    # a constant maps only to itself: (on a b) has no renaming in "c on b"
    assert not sym.goal_orbit(stacked("c", "b")) and sym.goal_orbit(stacked("a", "c"))


def test_tables_reach_a_fixpoint_through_same_state_recursion() -> None:
    """(t) -> (t) (noop) recursion at one state still yields the base case's end states."""
    d = hddl.parse_domain(
        "(define (domain r) (:predicates (p) (q)) (:task t :parameters ())"
        " (:method loop :parameters () :task (t) :ordered-subtasks (and (t) (noop)))"
        " (:method grow :parameters () :task (t) :ordered-subtasks (and (t) (set-q)))"
        " (:method base :parameters () :task (t) :ordered-subtasks (set-p))"
        " (:action noop :parameters ()) (:action set-p :parameters () :effect (p))"
        " (:action set-q :parameters () :precondition (p) :effect (q)))"
    )
    p = hddl.parse_problem("(define (problem q) (:domain r) (:htn :ordered-subtasks (t)) (:goal (and (p) (q))))")
    r = plan(d, p, timeout=None, max_nodes=BUDGET, search="tabled")
    assert r.status is PlanStatus.SOLVED and r.plan is not None
    assert hddl.verify(d, p, r.plan).ok
    assert [s.name for s in r.plan.steps if s.name != "noop"] == ["set-p", "set-q"]
    model = model_of(d, p)
    tables = Tables(model, _TO(model, min_actions(model)).order, Limits(max_nodes=BUDGET))
    t = next(i for i, g in enumerate(model.tasks) if g.name == "t") + len(model.actions)
    ends = tables.run(t, model.init)
    names = {frozenset(f for i, f in enumerate(model.facts) if s >> i & 1) for s in ends}
    assert names == {frozenset({"(p)"}), frozenset({"(p)", "(q)"})}


def test_tabled_search_on_the_blocksworld_example() -> None:
    root = Path(__file__).parent.parent / "examples" / "blocksworld"
    d = hddl.parse_domain(root / "domain.hddl")
    for pddl in sorted((root / "problems" / "basic").glob("*.pddl"))[:3]:
        gd, gp = hddl.goal_domain_and_problem(d, pddl)
        r = plan(gd, gp, timeout=None, max_nodes=BUDGET, search="tabled")
        assert r.status is PlanStatus.SOLVED and r.plan is not None
        assert hddl.verify(gd, gp, r.plan).ok



# the study's Claude Blocksworld domain builds towers of fixed heights only: through the
# achieve-goals wrapper, these problems were beyond the progression searches' 60 s.  Each is
# decided here by the portfolio member that decides it (orbit search proves the tall towers out
# of reach, tabling finds the plans) under a node budget, so the verdict does not depend on the
# machine's load; the portfolio's own times on them are a benchmark (benchmarks/plan_study.py).
CLAUDE = "blocksworld_null_claude_noTask_noExample.hddl"
STUDY_VERDICTS = [
    ("intermediate/1_9.pddl", PlanStatus.UNSOLVABLE),  # a six-block tower
    ("intermediate/1_10.pddl", PlanStatus.UNSOLVABLE),  # seven
    ("hard/2_7.pddl", PlanStatus.UNSOLVABLE),  # eight
    ("hard/2_6.pddl", PlanStatus.SOLVED),  # four two-block towers
    ("hard/hard_4.pddl", PlanStatus.SOLVED),  # two four-block towers
]


@pytest.mark.corpus
@pytest.mark.parametrize(("problem", "expected"), STUDY_VERDICTS, ids=[p for p, _ in STUDY_VERDICTS])
def test_study_wrapper_problems_are_decided(corpora: Path, problem: str, expected: PlanStatus) -> None:
    base = corpora / "vision2htn"
    domain = hddl.parse_domain(base / "outputs-sample" / CLAUDE)
    pddl = base / "planning_files" / "blocksworld" / "pddl_problems" / problem
    d, p = hddl.goal_domain_and_problem(domain, pddl)
    search = "tabled" if expected is PlanStatus.SOLVED else "orbit"
    r = plan(d, p, timeout=None, max_nodes=400_000, search=search)
    assert r.status is expected, r.message
    if expected is PlanStatus.SOLVED:
        assert r.plan is not None and hddl.verify(d, p, r.plan).ok


def test_orbit_search_alone_needs_symmetry() -> None:
    d = hddl.parse_domain(FIX / "infinite-domain.hddl")
    p = hddl.parse_problem(FIX / "infinite.hddl")
    r = plan(d, p, timeout=None, max_nodes=BUDGET, search="orbit")
    assert r.status in (PlanStatus.UNSOLVABLE, PlanStatus.TIMEOUT)
    if r.status is PlanStatus.TIMEOUT:
        assert "orbit search" in r.message


def _rename(facts: frozenset[str], perm: dict[str, str]) -> frozenset[str]:
    out = set()
    for f in facts:
        name, *args = f[1:-1].split()
        out.add(f"({' '.join([name, *(perm[a] for a in args)])})")
    return frozenset(out)


def _state_facts(towers: list[list[str]]) -> frozenset[str]:
    facts: set[str] = set()
    for tower in towers:
        facts.add(f"(on-table {tower[0]})")
        facts |= {f"(on {up} {down})" for down, up in itertools.pairwise(tower)}
        facts.add(f"(clear {tower[-1]})")
    return frozenset(facts)


@settings(max_examples=60, deadline=None)
@given(one=towers_st, two=towers_st)
def test_codes_are_equal_exactly_for_renamings(one: list[list[str]], two: list[list[str]]) -> None:
    """Soundness (equal codes only for renamings) checked against all 24 renamings; on these
    forests colour refinement is also complete, so every renaming gets the same code."""
    d, p = pairs(list(BLOCKS), [["a"], ["b"], ["c"], ["d"]], "(on a b)")
    model = model_of(d, p)
    sym = Symmetry(model)
    bit = {name: i for i, name in enumerate(model.facts)}
    a, b = _state_facts(one), _state_facts(two)

    def state(facts: frozenset[str]) -> int:
        return sum(1 << bit[f] for f in facts)

    renamings = [dict(zip(BLOCKS, perm, strict=True)) for perm in itertools.permutations(BLOCKS)]
    isomorphic = any(_rename(a, r) == b for r in renamings)
    net = (model.top,)
    assert (sym.code(state(a), net) == sym.code(state(b), net)) is isomorphic
    assert all(sym.code(state(_rename(a, r)), net) == sym.code(state(a), net) for r in renamings)


def test_too_deep_a_recursion_makes_tabling_give_up() -> None:
    """(t n400) recurses 400 levels before anything is done: beyond the tabled search's stack,
    which gives up with a reason, while the portfolio still solves it."""
    nums = [f"n{i}" for i in range(401)]
    d = hddl.parse_domain(
        "(define (domain deep) (:types num) (:predicates (succ ?a ?b - num) (zero ?n - num)"
        " (ticked ?n - num))"
        " (:task t :parameters (?n - num))"
        " (:method base :parameters (?n - num) :task (t ?n) :precondition (zero ?n)"
        "  :ordered-subtasks ())"
        " (:method step :parameters (?n ?p - num) :task (t ?n) :precondition (succ ?p ?n)"
        "  :ordered-subtasks (and (t ?p) (tick ?n)))"
        " (:action tick :parameters (?n - num) :effect (ticked ?n)))"
    )
    succ = " ".join(f"(succ {a} {b})" for a, b in itertools.pairwise(nums))
    p = hddl.parse_problem(
        f"(define (problem q) (:domain deep) (:objects {' '.join(nums)} - num)"
        f" (:htn :ordered-subtasks (t n400)) (:init (zero n0) {succ}) (:goal (ticked n400)))"
    )
    r = plan(d, p, timeout=None, max_nodes=BUDGET, search="tabled")
    assert r.status is PlanStatus.TIMEOUT and "gave up" in r.message
    assert r.stats.nodes_expanded < 10_000
    solved = plan(d, p, timeout=None, max_nodes=BUDGET)
    assert solved.status is PlanStatus.SOLVED and solved.plan is not None
    assert len(solved.plan.steps) == 400 and hddl.verify(d, p, solved.plan).ok
