"""The embedded planner: semantics on hand-written fixtures, statuses, limits, IPC problems.

Every plan a test gets is checked with the independent verifier (``hddl.verify``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from budgets import BUDGET
from hypothesis import given, settings
from hypothesis import strategies as st

import hddl
from hddl.planner import PlanResult, PlanStatus, plan

FIX = Path(__file__).parent / "fixtures" / "planner"


def load(domain: str, problem: str) -> tuple[hddl.Domain, hddl.Problem]:
    return (
        hddl.parse_domain(FIX / f"{domain}-domain.hddl"),
        hddl.parse_problem(FIX / f"{problem}.hddl"),
    )


def solve_verified(
    d: hddl.Domain, p: hddl.Problem, timeout: float | None = None, search: str = "auto"
) -> PlanResult:
    r = plan(d, p, timeout=timeout, search=search, max_nodes=BUDGET)
    assert r.status is PlanStatus.SOLVED, r.message
    assert r.plan is not None
    report = hddl.verify(d, p, r.plan)
    assert report.ok, report.to_text() + "\n" + hddl.write_plan(r.plan)
    return r


# --------------------------------------------------------------------------------------------
# semantics


def test_features_domain() -> None:
    """Negation, equality, forall/exists, or/imply, when, constants, either, free variables."""
    d, p = load("features", "features")
    r = solve_verified(d, p)
    assert r.plan is not None
    names = [s.name for s in r.plan.steps]
    assert names == [
        "switch-on-all", "move", "pick", "move", "drop", "move", "pick", "move", "drop", "check"
    ]
    # the free method variable ?from was bound from the state
    assert r.plan.steps[1].args == ("hall", "kitchen")
    assert {dc.method for dc in r.plan.decompositions} >= {"m-fetch", "m-goto-move", "m-light"}


@pytest.mark.parametrize("search", ["auto", "dfs", "gbfs", "tabled"])
def test_goal_is_enforced(search: str) -> None:
    d, p = load("goal", "goal-b")
    r = solve_verified(d, p, search=search)
    assert r.plan is not None and r.plan.actions == [("do-b", ())]
    assert [dc.method for dc in r.plan.decompositions] == ["m-b"]


@pytest.mark.parametrize("search", ["auto", "dfs", "gbfs", "tabled"])
def test_unsatisfiable_goal_is_proven_unsolvable(search: str) -> None:
    d, p = load("goal", "goal-both")
    r = plan(d, p, timeout=None, max_nodes=BUDGET, search=search)
    assert r.status is PlanStatus.UNSOLVABLE
    assert r.plan is None and "exhausted" in r.message


@pytest.mark.parametrize("search", ["auto", "dfs", "gbfs"])
def test_partial_order_interleaving(search: str) -> None:
    d, p = load("po", "po")
    r = solve_verified(d, p, search=search)
    assert r.plan is not None
    assert [s.name for s in r.plan.steps] == ["open", "enter", "finish"]
    assert r.stats.extra["total_order"] is False


def test_method_precondition_is_checked_when_applied() -> None:
    d, p = load("mprec", "mprec")
    r = solve_verified(d, p)
    assert r.plan is not None
    assert r.plan.actions == [("clear", ()), ("set-p", ())]
    assert [dc.method for dc in r.plan.decompositions] == ["m-no-p"]
    # the compiled precondition action never shows in the plan
    assert not any(s.name.startswith("__") for s in r.plan.steps)


def test_delete_before_add_and_htn_parameters() -> None:
    d, p = load("misc", "misc")
    r = solve_verified(d, p)
    assert r.plan is not None
    # refresh deletes and adds (fresh b2): the add wins, so spray can follow
    assert r.plan.actions == [("refresh", ("b2",)), ("spray", ("b2",))]
    # the existentially bound ?x became b2, the only paintable block
    assert r.plan.decompositions[0].args == ("b2",)


@pytest.mark.parametrize("search", ["auto", "dfs", "gbfs", "tabled"])
def test_recursive_wrapper_solvable(search: str) -> None:
    d, p = load("wrapper", "wrapper-solvable")
    r = solve_verified(d, p, search=search)
    assert r.plan is not None and len(r.plan.steps) >= 3


@pytest.mark.parametrize("search", ["auto", "dfs", "gbfs", "tabled"])
def test_recursive_wrapper_loop_detection_terminates(search: str) -> None:
    """achieve-goals recurses without bound; the visited set makes the space finite."""
    d, p = load("wrapper", "wrapper-unsolvable")
    r = plan(d, p, timeout=None, max_nodes=100_000, search=search)
    assert r.status is PlanStatus.UNSOLVABLE


def test_timeout_is_enforced_from_inside() -> None:
    d, p = load("infinite-po", "infinite-po")
    r = plan(d, p, timeout=0.5)
    # the space is infinite: TIMEOUT on any machine; how close to the deadline it stops is
    # measured by benchmarks/limits.py, here only a margin no load can reach
    assert r.status is PlanStatus.TIMEOUT
    assert r.stats.time_total < 300
    assert r.stats.nodes_expanded > 0


def test_progression_alone_cannot_decide_left_recursion() -> None:
    d, p = load("infinite", "infinite")
    for search in ("dfs", "gbfs"):
        r = plan(d, p, timeout=None, max_nodes=2_000, search=search)
        assert r.status is PlanStatus.NODE_LIMIT


@pytest.mark.parametrize("search", ["auto", "tabled"])
def test_tabling_decides_left_recursion(search: str) -> None:
    d, p = load("infinite", "infinite")
    r = plan(d, p, timeout=None, max_nodes=20_000, search=search)
    assert r.status is PlanStatus.UNSOLVABLE


def test_tabled_search_needs_a_total_order() -> None:
    d, p = load("infinite-po", "infinite-po")
    r = plan(d, p, search="tabled")
    assert r.status is PlanStatus.ERROR and "totally ordered" in r.message


def test_zero_timeout() -> None:
    d, p = load("features", "features")
    assert plan(d, p, timeout=0).status is PlanStatus.TIMEOUT


def test_memory_limit() -> None:
    """In a fresh process: ``memory_mb`` is what the run may add to its process's resident
    memory, and a long-lived test worker holds freed memory the search would reuse first."""
    import subprocess
    import sys

    code = (f"import hddl; from pathlib import Path; F = Path({str(FIX)!r});"
            "d = hddl.parse_domain(F / 'infinite-po-domain.hddl');"
            "p = hddl.parse_problem(F / 'infinite-po.hddl');"
            f"print(hddl.plan(d, p, timeout=None, max_nodes={BUDGET}, memory_mb=1).status.value)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True).stdout.split()  # a hang guard only
    assert out == ["memout"]


def test_errors_are_statuses_not_exceptions() -> None:
    d = hddl.parse_domain("(define (domain d) (:task t :parameters ()))")
    p = hddl.parse_problem("(define (problem q) (:domain d) (:htn :subtasks (nothing)))")
    r = plan(d, p)
    assert r.status is PlanStatus.ERROR and "nothing" in r.message
    r = plan(d, hddl.parse_problem("(define (problem q) (:domain d) (:init))"))
    assert r.status is PlanStatus.ERROR and ":htn" in r.message
    assert plan(d, p, search="bogus").status is PlanStatus.ERROR
    r = plan("(define (domain d", p)
    assert r.status is PlanStatus.ERROR


def test_accepts_paths_and_text() -> None:
    r = plan(FIX / "goal-domain.hddl", (FIX / "goal-b.hddl").read_text())
    assert r.status is PlanStatus.SOLVED


def test_statistics() -> None:
    d, p = load("features", "features")
    r = solve_verified(d, p)
    s = r.stats
    assert s.ground_actions > 0 and s.ground_methods > 0 and s.ground_tasks > 0 and s.facts > 0
    assert s.nodes_expanded > 0 and s.nodes_generated > 0
    assert s.time_total >= s.time_ground >= 0 and s.search
    assert s.to_dict()["facts"] == s.facts


def test_deterministic() -> None:
    d, p = load("wrapper", "wrapper-solvable")
    a = plan(d, p).plan
    b = plan(d, p).plan
    assert a is not None and a == b


def test_empty_network_checks_goal() -> None:
    d = hddl.parse_domain("(define (domain d) (:predicates (p)) (:action a :parameters ()))")
    ok = hddl.parse_problem("(define (problem q) (:domain d) (:htn :subtasks ()) (:init (p)) (:goal (p)))")
    bad = hddl.parse_problem("(define (problem q) (:domain d) (:htn :subtasks ()) (:init) (:goal (p)))")
    r = solve_verified(d, ok)
    assert r.plan is not None and r.plan.steps == ()
    assert plan(d, bad).status is PlanStatus.UNSOLVABLE


LAMPS = ("l1", "l2", "l3")


@settings(max_examples=25, deadline=None)
@given(
    init=st.lists(st.booleans(), min_size=3, max_size=3),
    goal=st.lists(st.sampled_from([None, True, False]), min_size=3, max_size=3),
)
def test_wrapper_property(init: list[bool], goal: list[bool | None]) -> None:
    """Any lamp goal is reachable by toggling: always SOLVED, and the plan verifies."""
    d = hddl.parse_domain(FIX / "wrapper-domain.hddl")
    facts = " ".join(f"({'on' if v else 'off'} {n})" for n, v in zip(LAMPS, init, strict=True))
    goals = " ".join(f"({'on' if v else 'off'} {n})" for n, v in zip(LAMPS, goal, strict=True) if v is not None)
    p = hddl.parse_problem(
        f"(define (problem w) (:domain wrapper) (:objects l1 l2 l3 - lamp)"
        f" (:htn :ordered-subtasks (achieve-goals)) (:init {facts}) (:goal (and {goals})))"
    )
    solve_verified(d, p)


# --------------------------------------------------------------------------------------------
# IPC 2020 feature tests and a few fast competition problems

FEATURES = [
    "abort-iteration",
    "arguments",
    "constants",
    "empty-methods-empty-plan",
    "forall",
    "forall2",
    "only-primitive",
    "sortof",
    "synonymes",
]


@pytest.mark.corpus
@pytest.mark.parametrize("name", FEATURES)
def test_ipc_feature_tests(corpora: Path, name: str) -> None:
    base = corpora / "ipc2020" / "tests" / "ipc2020-feature-tests"
    d = hddl.parse_domain(base / f"{name}-domain.hddl")
    p = hddl.parse_problem(base / f"{name}.hddl")
    r = solve_verified(d, p)
    assert r.plan is not None
    ref_file = next(
        (f for f in (base / "plans").glob(f"{name}.*") if f.is_file()), None
    )
    if ref_file is not None:
        ref = hddl.parse_plan(ref_file)
        assert [s.name for s in r.plan.steps] == [s.name for s in ref.steps]
        assert hddl.verify(d, p, ref).ok


IPC = [
    ("total-order/Blocksworld-GTOHP", "p01.hddl"),
    ("total-order/Depots", "p01.hddl"),
    ("total-order/Rover-GTOHP", "p01.hddl"),
    ("total-order/Towers", "pfile_02.hddl"),
    ("total-order/Transport", "pfile01.hddl"),
    ("partial-order/Transport", "pfile01.hddl"),
    ("partial-order/Rover", "pfile02.hddl"),
    ("partial-order/Satellite", "1obs-2sat-1mod.hddl"),
]


@pytest.mark.corpus
@pytest.mark.parametrize(("folder", "problem"), IPC, ids=[f"{a}/{b}" for a, b in IPC])
def test_ipc_problems(corpora: Path, folder: str, problem: str) -> None:
    base = corpora / "ipc2020" / folder
    d = hddl.parse_domain(base / "domain.hddl")
    p = hddl.parse_problem(base / problem)
    r = solve_verified(d, p)
    assert r.plan is not None and len(r.plan.steps) > 0


@pytest.mark.parametrize(
    ("domain", "problem"),
    [("features", "features"), ("po", "po"), ("wrapper", "wrapper-solvable"), ("goal", "goal-both")],
)
def test_planning_leaves_no_cyclic_garbage(domain: str, problem: str) -> None:
    """plan() pauses the cyclic garbage collector, so whatever it builds must be freed by
    reference counting alone (self-referencing closures would pile up during a search)."""
    import gc

    d, p = load(domain, problem)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        r = plan(d, p, timeout=None, max_nodes=BUDGET)
        assert r.status in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE)
        assert gc.collect() == 0
    finally:
        if was:
            gc.enable()
