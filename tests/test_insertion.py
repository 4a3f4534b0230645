"""Task-insertion planning: the fewest inserted actions, known by hand on small domains."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from budgets import BUDGET
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from hddl.planner import command
from tests.conftest import require_corpora

# b and c are the hierarchy's; a makes b applicable, e makes c applicable; no method uses a or e
TWO = """(define (domain two) (:predicates (p) (q) (r))
  (:task t) (:method m :parameters () :task (t) :ordered-subtasks (and (b) (c)))
  (:action a :parameters () :precondition () :effect (p))
  (:action e :parameters () :precondition () :effect (r))
  (:action b :parameters () :precondition (p) :effect (q))
  (:action c :parameters () :precondition (and (q) (r)) :effect ()))"""
TWO_P = "(define (problem two) (:domain two) (:htn :subtasks (t)) (:init))"

# Overcooked in small: the hierarchy can carry a dish and serve it, but no method puts it on the
# table, so the hand-over between the two agents needs the one action nobody uses
HANDOVER = """(define (domain handover) (:requirements :typing :hierarchy)
  (:types agent item)
  (:predicates (holds ?a - agent ?i - item) (on-table ?i - item) (served ?i - item) (free ?a - agent))
  (:task serve :parameters (?a - agent ?i - item))
  (:task take :parameters (?a - agent ?i - item))
  (:method m-serve :parameters (?a - agent ?i - item) :task (serve ?a ?i)
    :ordered-subtasks (and (take ?a ?i) (deliver ?a ?i)))
  (:method m-take :parameters (?a - agent ?i - item) :task (take ?a ?i)
    :ordered-subtasks (and (pick-up ?a ?i)))
  (:action pick-up :parameters (?a - agent ?i - item)
    :precondition (and (on-table ?i) (free ?a))
    :effect (and (holds ?a ?i) (not (on-table ?i)) (not (free ?a))))
  (:action drop-off :parameters (?a - agent ?i - item)
    :precondition (holds ?a ?i)
    :effect (and (on-table ?i) (free ?a) (not (holds ?a ?i))))
  (:action deliver :parameters (?a - agent ?i - item)
    :precondition (holds ?a ?i)
    :effect (and (served ?i) (free ?a) (not (holds ?a ?i)))))"""
HANDOVER_P = """(define (problem handover) (:domain handover)
  (:objects alex bob - agent dish - item)
  (:htn :ordered-subtasks (and (serve bob dish)))
  (:init (holds alex dish) (free bob))
  (:goal (served dish)))"""


def _chain(n: int) -> tuple[str, str]:
    """A domain whose one method needs fact f<n>; f<i+1> is added by action s<i>, which needs
    f<i>; f0 holds.  No method uses the s actions, so exactly n insertions are needed."""
    preds = " ".join(f"(f{i})" for i in range(n + 1))
    steps = "\n".join(
        f"(:action s{i} :parameters () :precondition (f{i}) :effect (f{i + 1}))" for i in range(n)
    )
    dom = f"""(define (domain chain) (:predicates {preds} (done))
      (:task t) (:method m :parameters () :task (t) :ordered-subtasks (and (finish)))
      (:action finish :parameters () :precondition (f{n}) :effect (done))
      {steps})"""
    prob = "(define (problem c) (:domain chain) (:htn :subtasks (t)) (:init (f0)) (:goal (done)))"
    return dom, prob


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_chain_needs_exactly_n_insertions(n: int) -> None:
    dom, prob = _chain(n)
    r = hddl.plan(dom, prob, insertion=True, max_insertions=5)
    assert r.status is hddl.PlanStatus.SOLVED, r.message
    assert [i.action for i in r.insertions] == [f"(s{i})" for i in range(n)]
    assert [i.position for i in r.insertions] == list(range(n))
    assert all(i.after == 0 for i in r.insertions)
    assert r.plan is not None and r.plan.actions[-1] == ("finish", ())
    assert r.stats.extra["insertions"] == n
    report = hddl.verify(dom, prob, r.plan, insertion=True)
    assert report.ok, report.to_text()
    assert [d.code for d in report.diagnostics] == ["H930"] * n
    # one insertion fewer than needed: proven impossible, and the message says so
    if n:
        short = hddl.plan(dom, prob, insertion=True, max_insertions=n - 1)
        assert short.status is hddl.PlanStatus.UNSOLVABLE
        assert f"within {n - 1} inserted action" in short.message
        assert short.plan is None and short.insertions == ()


def test_zero_insertions_is_an_ordinary_plan() -> None:
    dom, prob = _chain(0)
    r = hddl.plan(dom, prob, insertion=True, max_insertions=0)
    assert r.solved and r.insertions == () and "without inserted actions" in r.message
    ordinary = hddl.plan(dom, prob)
    assert ordinary.plan is not None and r.plan is not None
    assert hddl.write_plan(r.plan) == hddl.write_plan(ordinary.plan)
    assert hddl.verify(dom, prob, r.plan).ok  # no insertion flag needed


def test_two_insertions_placed_where_needed() -> None:
    r = hddl.plan(TWO, TWO_P, insertion=True)
    assert r.solved, r.message
    assert sorted(i.action for i in r.insertions) == ["(a)", "(e)"]
    assert r.plan is not None
    names = [s.name for s in r.plan.steps]
    # a before b, e before c: both inserted steps are where the plan needs them
    assert names.index("a") < names.index("b") and names.index("e") < names.index("c")
    for i in r.insertions:
        assert r.plan.steps[i.position].name == i.name
        assert i.after == sum(1 for s in r.plan.steps[: i.position] if s.name in ("b", "c"))
    # the decomposition names only the hierarchy's steps; the inserted ones are outside it
    listed = {c for d in r.plan.decompositions for c in d.children}
    assert {i.position for i in r.insertions}.isdisjoint(listed)
    text = hddl.write_plan(r.plan)
    assert hddl.verify(TWO, TWO_P, text, insertion=True).ok
    plain = hddl.verify(TWO, TWO_P, text)
    assert sorted(d.code for d in plain.errors) == ["H917", "H917"]
    one = hddl.plan(TWO, TWO_P, insertion=True, max_insertions=1)
    assert one.status is hddl.PlanStatus.UNSOLVABLE and "within 1 inserted action:" in one.message


def test_action_reachable_only_through_insertion_is_grounded() -> None:
    # the ordinary grounder prunes m-serve: nothing the hierarchy does puts the dish on the table
    assert hddl.plan(HANDOVER, HANDOVER_P).status is hddl.PlanStatus.UNSOLVABLE
    r = hddl.plan(HANDOVER, HANDOVER_P, insertion=True, max_insertions=3)
    assert r.solved, r.message
    assert [(i.action, i.position, i.after) for i in r.insertions] == [("(drop-off alex dish)", 0, 0)]
    assert r.plan is not None
    assert r.plan.actions == [("drop-off", ("alex", "dish")), ("pick-up", ("bob", "dish")), ("deliver", ("bob", "dish"))]
    assert hddl.verify(HANDOVER, HANDOVER_P, r.plan, insertion=True).ok


def test_unsolvable_even_with_insertions() -> None:
    # b needs p without r, and the only way to p adds r as well: the search space is exhausted
    dom = """(define (domain x) (:requirements :negative-preconditions) (:predicates (p) (r))
      (:task t) (:method m :parameters () :task (t) :ordered-subtasks (and (b)))
      (:action a :parameters () :precondition () :effect (and (p) (r)))
      (:action b :parameters () :precondition (and (p) (not (r))) :effect ()))"""
    prob = "(define (problem x) (:domain x) (:htn :subtasks (t)) (:init))"
    r = hddl.plan(dom, prob, insertion=True)
    assert r.status is hddl.PlanStatus.UNSOLVABLE
    assert "even with inserted actions" in r.message and "within" not in r.message
    # c needs (z), which no action adds: the grounder already shows that nothing can help
    dom1 = TWO.replace("(and (q) (r))", "(and (q) (r) (z))").replace("(r))\n", "(r) (z))\n", 1)
    r1 = hddl.plan(dom1, TWO_P, insertion=True, max_insertions=4)
    assert r1.status is hddl.PlanStatus.UNSOLVABLE
    assert "cannot help" in r1.message
    # a task without methods cannot be refined, whatever is inserted
    dom2 = TWO.replace("(:task t)", "(:task t) (:task u)")
    p2 = TWO_P.replace("(t)", "(u)")
    r2 = hddl.plan(dom2, p2, insertion=True)
    assert r2.status is hddl.PlanStatus.UNSOLVABLE
    assert "cannot help" in r2.message


def test_goal_reached_by_insertions_after_the_network() -> None:
    # the network is empty; the goal needs a then b
    prob = "(define (problem g) (:domain two) (:htn :subtasks ()) (:init) (:goal (q)))"
    r = hddl.plan(TWO, prob, insertion=True, max_insertions=2)
    assert r.solved and [i.action for i in r.insertions] == ["(a)", "(b)"]
    assert r.plan is not None and r.plan.roots == ()


PO = """(define (domain po) (:predicates (door-open) (inside) (lit))
  (:task visit)
  (:method m :parameters () :task (visit)
    :subtasks (and (t1 (enter)) (t2 (light)))
    :ordering ())
  (:action open :parameters () :precondition () :effect (door-open))
  (:action enter :parameters () :precondition (door-open) :effect (inside))
  (:action light :parameters () :precondition (inside) :effect (lit)))"""
PO_P = "(define (problem po) (:domain po) (:htn :subtasks (visit)) (:init) (:goal (lit)))"


def test_partial_order_insertion_and_interleaving() -> None:
    r = hddl.plan(PO, PO_P, insertion=True, max_insertions=2)
    assert r.solved, r.message
    assert r.stats.extra["total_order"] is False
    assert [i.action for i in r.insertions] == ["(open)"]
    assert r.plan is not None and r.plan.actions == [("open", ()), ("enter", ()), ("light", ())]
    assert hddl.verify(PO, PO_P, r.plan, insertion=True).ok


def test_limits_and_bad_input() -> None:
    r = hddl.plan(TWO, TWO_P, insertion=True, max_insertions=-1)
    assert r.status is hddl.PlanStatus.ERROR and "max_insertions" in r.message
    r = hddl.plan(TWO, TWO_P, insertion=True, timeout=0)
    assert r.status is hddl.PlanStatus.TIMEOUT
    r = hddl.plan("(define (domain", TWO_P, insertion=True)
    assert r.status is hddl.PlanStatus.ERROR and "1:" in r.message
    no_htn = "(define (problem q) (:domain two) (:init))"
    r = hddl.plan(TWO, no_htn, insertion=True)
    assert r.status is hddl.PlanStatus.ERROR and ":htn" in r.message


def test_node_budget_is_deterministic() -> None:
    # the same search twice expands the same nodes (no clock in the verdict)
    a = hddl.plan(HANDOVER, HANDOVER_P, insertion=True, max_insertions=3)
    b = hddl.plan(HANDOVER, HANDOVER_P, insertion=True, max_insertions=3)
    assert a.stats.nodes_expanded == b.stats.nodes_expanded
    assert a.plan == b.plan and a.insertions == b.insertions


# ---------------------------------------------------------------------------- CLI


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser(prog="hddl plan")
    command.add_arguments(parser)
    code = command.run(parser.parse_args(list(argv)))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def two_files(tmp_path: Path) -> tuple[str, str]:
    (tmp_path / "d.hddl").write_text(TWO)
    (tmp_path / "p.hddl").write_text(TWO_P)
    return str(tmp_path / "d.hddl"), str(tmp_path / "p.hddl")


def test_cli_insert(capsys: pytest.CaptureFixture[str], two_files: tuple[str, str]) -> None:
    code, out, err = _cli(capsys, *two_files, "--insert")
    assert code == 0
    assert "solved with 2 inserted actions" in err
    assert err.count("inserted: step") == 2 and "(a)" in err and "(e)" in err
    assert hddl.verify(TWO, TWO_P, out, insertion=True).ok


def test_cli_insert_bound(capsys: pytest.CaptureFixture[str], two_files: tuple[str, str]) -> None:
    code, out, err = _cli(capsys, *two_files, "--insert", "1")
    assert code == 1 and out == ""
    assert "unsolvable within 1 inserted action" in err
    code, out, err = _cli(capsys, *two_files, "--insert", "2", "--format", "json")
    assert code == 0
    doc = json.loads(out)
    assert doc["status"] == "solved"
    assert sorted(i["name"] for i in doc["insertions"]) == ["a", "e"]
    assert {i["position"] for i in doc["insertions"]} <= {s["id"] for s in doc["plan"]["steps"]}
    code, _, err = _cli(capsys, *two_files, "--insert", "-3")
    assert code == 2 and "K >= 0" in err


def test_cli_without_insert_has_no_insertions_key(capsys: pytest.CaptureFixture[str], two_files: tuple[str, str]) -> None:
    code, out, _ = _cli(capsys, *two_files, "--format", "json")
    assert code == 1
    assert "insertions" not in json.loads(out)


# ---------------------------------------------------------------------------- IPC 2020

_IPC = [
    ("partial-order/Transport", "domain.hddl", "pfile01.hddl"),
    ("partial-order/Satellite", "domain.hddl", "2obs-1sat-1mod.hddl"),
    ("total-order/Depots", "domain.hddl", "p01.hddl"),
    ("total-order/Blocksworld-GTOHP", "domain.hddl", "p01.hddl"),
]


@pytest.mark.corpus
@pytest.mark.parametrize(("folder", "domain", "problem"), _IPC, ids=[f"{p[0]}/{p[2]}" for p in _IPC])
def test_ipc_problems_need_no_insertion(folder: str, domain: str, problem: str) -> None:
    base = require_corpora() / "ipc2020" / folder
    d, p = hddl.parse_domain(base / domain), hddl.parse_problem(base / problem)
    r = hddl.plan(d, p, insertion=True, max_insertions=1, timeout=None, max_nodes=BUDGET)
    assert r.solved and r.insertions == (), r.message
    assert r.plan is not None and hddl.verify(d, p, r.plan).ok


# ---------------------------------------------------------------------------- properties

_FACTS = ["p0", "p1", "p2", "p3"]


@st.composite
def _random_problem(draw: st.DrawFn) -> tuple[str, str]:
    """A small propositional domain: a few actions with random preconditions and effects, one
    task with one or two methods over some of them (total or partial order), a random goal."""
    n_actions = draw(st.integers(2, 5))
    lits = st.lists(st.sampled_from(_FACTS), max_size=2, unique=True)
    actions = []
    for i in range(n_actions):
        pre = draw(lits)
        add = draw(lits)
        dele = [f for f in draw(lits) if f not in add]
        pre_s = "(and " + " ".join(f"({f})" for f in pre) + ")"
        eff_s = "(and " + " ".join([f"({f})" for f in add] + [f"(not ({f}))" for f in dele]) + ")"
        actions.append(f"(:action a{i} :parameters () :precondition {pre_s} :effect {eff_s})")
    methods = []
    for j in range(draw(st.integers(1, 2))):
        subs = draw(st.lists(st.integers(0, n_actions - 1), min_size=1, max_size=3))
        body = " ".join(f"(s{k} (a{a}))" for k, a in enumerate(subs))
        if draw(st.booleans()):
            methods.append(f"(:method m{j} :parameters () :task (t) :ordered-subtasks (and {body}))")
        else:
            methods.append(f"(:method m{j} :parameters () :task (t) :subtasks (and {body}))")
    goal = draw(st.lists(st.sampled_from(_FACTS), max_size=2, unique=True))
    init = draw(st.lists(st.sampled_from(_FACTS), max_size=2, unique=True))
    dom = (
        "(define (domain r) (:requirements :negative-preconditions) (:predicates "
        + " ".join(f"({f})" for f in _FACTS)
        + ") (:task t) "
        + " ".join(methods)
        + " "
        + " ".join(actions)
        + ")"
    )
    prob = (
        "(define (problem r) (:domain r) (:htn :subtasks (t)) (:init "
        + " ".join(f"({f})" for f in init)
        + ") (:goal (and "
        + " ".join(f"({f})" for f in goal)
        + ")))"
    )
    return dom, prob


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_random_problem())
def test_random_problems_fewest_insertions(pair: tuple[str, str]) -> None:
    dom, prob = pair
    r = hddl.plan(dom, prob, insertion=True, max_insertions=4)
    ordinary = hddl.plan(dom, prob, search="dfs")
    assert r.status in (hddl.PlanStatus.SOLVED, hddl.PlanStatus.UNSOLVABLE), r.message
    if ordinary.solved:
        assert r.solved and r.insertions == ()
    if not r.solved:
        assert not ordinary.solved
        return
    assert r.plan is not None
    report = hddl.verify(dom, prob, r.plan, insertion=True)
    assert report.ok, report.to_text()
    assert report.codes().count("H930") == len(r.insertions)
    for i in r.insertions:
        assert (r.plan.steps[i.position].name, r.plan.steps[i.position].args) == (i.name, i.args)
    # fewest: one fewer is proven impossible
    if r.insertions:
        fewer = hddl.plan(dom, prob, insertion=True, max_insertions=len(r.insertions) - 1)
        assert fewer.status is hddl.PlanStatus.UNSOLVABLE, fewer.message
    # and the hierarchy's steps alone explain as a refinement once the inserted are dropped
    inserted = {i.position for i in r.insertions}
    own = [(s.name, s.args) for s in r.plan.steps if s.id not in inserted]
    e = hddl.explain(dom, prob, own, goal=False)
    assert e.status is not hddl.ExplainStatus.ERROR
    if not r.insertions:
        assert e.explained, e.message
        assert e.plan is not None and hddl.verify(dom, prob, e.plan).ok


def test_node_budget_reports_a_lower_bound() -> None:
    from hddl.planner.insertion import plan_with_insertion

    dom, prob = _chain(3)
    bounds = []
    for budget in (1, 6, 8):
        r = plan_with_insertion(dom, prob, max_nodes=budget)
        assert r.status is hddl.PlanStatus.NODE_LIMIT and r.plan is None
        assert f"within the node budget of {budget} expansions" in r.message
        bounds.append(r.stats.extra["insertions_lower_bound"])
        assert f"every plan needs at least {bounds[-1]} inserted action" in r.message
    # the bound only grows with the budget, and never passes the true minimum (3)
    assert bounds == sorted(bounds) and bounds[0] >= 1 and bounds[-1] <= 3
    full = plan_with_insertion(dom, prob, max_nodes=1000)
    assert full.solved and len(full.insertions) == 3
    # the same through hddl.plan; without insertion the budget bounds the ordinary search
    assert hddl.plan(dom, prob, insertion=True, max_nodes=6).stats.extra["insertions_lower_bound"] == bounds[1]
    plain = hddl.plan(dom, prob, max_nodes=6)
    assert plain.status is hddl.PlanStatus.UNSOLVABLE  # no plan without inserted actions


@pytest.mark.parametrize("which", ["insertion", "explain", "explain-unexplained", "po"])
def test_no_cyclic_garbage(which: str) -> None:
    """Both run with the cyclic collector paused, so what they build must be freed by
    reference counting alone."""
    import gc

    d, p = hddl.parse_domain(HANDOVER), hddl.parse_problem(HANDOVER_P)
    po_d, po_p = hddl.parse_domain(PO), hddl.parse_problem(PO_P)
    trace = ["(drop-off alex dish)", "(pick-up bob dish)", "(deliver bob dish)"]
    # imports (of the modules, of the regular expressions they compile) leave cycles: warm up
    hddl.plan(d, p, insertion=True, max_insertions=2)
    hddl.explain(d, p, trace)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        if which == "insertion":
            assert hddl.plan(d, p, insertion=True, max_insertions=2).solved
        elif which == "po":
            assert hddl.plan(po_d, po_p, insertion=True).solved
        elif which == "explain":
            assert hddl.explain(d, p, trace[1:]).status is hddl.ExplainStatus.NOT_EXPLAINED
        else:
            assert hddl.explain(d, p, trace).status is hddl.ExplainStatus.NOT_EXPLAINED
        assert gc.collect() == 0
    finally:
        if was:
            gc.enable()


def test_actions_nothing_reads_are_never_inserted() -> None:
    # noise adds (z), which no precondition or goal reads: inserting it can never help
    dom = TWO.replace("(r))\n", "(r) (z))\n", 1).replace(
        "(:action e", "(:action noise :parameters () :precondition () :effect (z))\n  (:action e"
    )
    r = hddl.plan(dom, TWO_P, insertion=True)
    assert r.solved and sorted(i.action for i in r.insertions) == ["(a)", "(e)"]
    assert r.stats.extra["insertable_actions"] == 5
    # noise, and c, which has no effect at all
    assert r.stats.extra["relevant_insertable_actions"] == 3
