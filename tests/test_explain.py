"""``hddl.explain``: is an observed action sequence a refinement of the hierarchy?"""

from __future__ import annotations

import argparse
import itertools
import random
from pathlib import Path

import pytest
from budgets import BUDGET
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from hddl.validation import command as check_command
from tests.conftest import require_corpora
from tests.test_insertion import HANDOVER, HANDOVER_P, _random_problem

STATE = HANDOVER_P.replace("(:htn :ordered-subtasks (and (serve bob dish)))", "")

# two deliveries of a partial-order method: fetch and bring may interleave across items
PO = """(define (domain po) (:requirements :typing :hierarchy)
  (:types item)
  (:predicates (fetched ?i - item) (brought ?i - item))
  (:task move :parameters (?i - item))
  (:task both :parameters (?a - item ?b - item))
  (:method m-move :parameters (?i - item) :task (move ?i)
    :ordered-subtasks (and (fetch ?i) (bring ?i)))
  (:method m-both :parameters (?a - item ?b - item) :task (both ?a ?b)
    :subtasks (and (t1 (move ?a)) (t2 (move ?b))))
  (:action fetch :parameters (?i - item) :precondition (not (fetched ?i)) :effect (fetched ?i))
  (:action bring :parameters (?i - item) :precondition (fetched ?i) :effect (brought ?i)))"""
PO_P = """(define (problem po) (:domain po) (:objects x y - item)
  (:htn :subtasks (both x y)) (:init) (:goal (and (brought x) (brought y))))"""


def test_explained_sequence_in_root_mode_verifies() -> None:
    r = hddl.explain(HANDOVER, STATE, ["(pick-up bob dish)"])
    # pick-up needs the dish on the table: not executable from this state
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED and "not executable" in r.message
    trace = ["(drop-off alex dish)", "(pick-up bob dish)", "(deliver bob dish)"]
    # a state where bob can start: the dish is on the table
    state = STATE.replace("(holds alex dish) (free bob)", "(on-table dish) (free bob) (free alex)")
    r = hddl.explain(HANDOVER, state, [*trace[1:], "(pick-up alex dish)"])
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED
    r = hddl.explain(HANDOVER, state, trace[1:])
    assert r.explained, r.message
    assert r.roots == ("(serve bob dish)",)
    assert r.prefix == r.length == 2 and r.unexplained is None
    assert r.plan is not None and r.problem is not None
    assert r.plan.actions == [("pick-up", ("bob", "dish")), ("deliver", ("bob", "dish"))]
    report = hddl.verify(HANDOVER, r.problem, r.plan)
    assert report.ok and report.errors == [], report.to_text()
    assert [d.code for d in r.diagnostics] == ["H932"]


def test_two_root_instances_in_sequence() -> None:
    state = STATE.replace("(holds alex dish) (free bob)", "(on-table dish) (free bob) (free alex)")
    state = state.replace("dish - item", "dish cup - item").replace("(on-table dish)", "(on-table dish) (on-table cup)")
    trace = ["(pick-up bob dish)", "(deliver bob dish)", "(pick-up alex cup)", "(deliver alex cup)"]
    r = hddl.explain(HANDOVER, state, trace)
    assert r.explained and r.roots == ("(serve bob dish)", "(serve alex cup)")
    assert r.problem is not None and r.problem.htn is not None
    assert [s.task for s in r.problem.htn.network.subtasks] == ["serve", "serve"]
    assert r.plan is not None and hddl.verify(HANDOVER, r.problem, r.plan).ok
    # interleaved instances need interleave=True
    mixed = [trace[0], trace[2], trace[1], trace[3]]
    assert hddl.explain(HANDOVER, state, mixed).status is hddl.ExplainStatus.NOT_EXPLAINED
    r = hddl.explain(HANDOVER, state, mixed, interleave=True)
    assert r.explained, r.message
    assert r.plan is not None and r.problem is not None
    assert hddl.verify(HANDOVER, r.problem, r.plan).ok


def test_unexplained_demonstration_names_prefix_action_and_blocked_method() -> None:
    trace = ["(drop-off alex dish)", "(pick-up bob dish)", "(deliver bob dish)"]
    for problem in (HANDOVER_P, STATE):
        r = hddl.explain(HANDOVER, problem, trace)
        assert r.status is hddl.ExplainStatus.NOT_EXPLAINED
        assert r.prefix == 0 and r.unexplained == ("drop-off", ("alex", "dish"))
        assert r.plan is None and r.problem is None
        assert hddl.Blocked("(take bob dish)", "m-take", "(pick-up bob dish)") in r.blocked
        assert "action 0 (drop-off alex dish) is not" in r.message
        assert [d.code for d in r.diagnostics] == ["H931"]
    # with the network, only bob's serve is a candidate
    r = hddl.explain(HANDOVER, HANDOVER_P, trace)
    assert [str(b) for b in r.blocked] == ["m-take of (take bob dish) expected (pick-up bob dish)"]


def test_prefix_and_first_unexplained_action_later_in_the_sequence() -> None:
    d = """(define (domain d) (:predicates (p) (q))
      (:task t) (:method m :parameters () :task (t) :ordered-subtasks (and (a) (b) (c)))
      (:action a :parameters () :precondition () :effect (p))
      (:action b :parameters () :precondition (p) :effect (q))
      (:action c :parameters () :precondition (q) :effect ())
      (:action x :parameters () :precondition () :effect ()))"""
    s = "(define (problem s) (:domain d) (:init))"
    r = hddl.explain(d, s, ["(a)", "(b)", "(x)", "(c)"])
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED
    assert (r.prefix, r.unexplained) == (2, ("x", ()))
    assert [str(b) for b in r.blocked] == ["m of (t) expected (c)"]
    # every action explained, but the refinement cannot end after them
    r = hddl.explain(d, s, ["(a)", "(b)"])
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED
    assert r.prefix == 2 and r.unexplained is None and "no refinement ends there" in r.message
    # the empty sequence is explained by no root-task instance at all
    r = hddl.explain(d, s, [])
    assert r.explained and r.roots == ()


def test_partial_order_interleavings() -> None:
    orders = [
        ["(fetch x)", "(bring x)", "(fetch y)", "(bring y)"],
        ["(fetch x)", "(fetch y)", "(bring y)", "(bring x)"],
        ["(fetch y)", "(fetch x)", "(bring x)", "(bring y)"],
    ]
    for trace in orders:
        r = hddl.explain(PO, PO_P, trace)
        assert r.explained, (trace, r.message)
        assert r.plan is not None
        assert hddl.verify(PO, PO_P, r.plan).ok
    # bring before fetch of the same item breaks m-move's order (and executability)
    r = hddl.explain(PO, PO_P, ["(fetch x)", "(bring y)", "(fetch y)", "(bring x)"])
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED and r.prefix == 1
    assert r.unexplained == ("bring", ("y",))


@pytest.mark.parametrize("goal", ["(not (brought y))", "(and (fetched x) (not (fetched x)))"])
def test_goal_is_checked_in_network_mode(goal: str) -> None:
    problem = PO_P.replace("(brought y)", goal)
    trace = ["(fetch x)", "(bring x)", "(fetch y)", "(bring y)"]
    r = hddl.explain(PO, problem, trace)
    assert r.status is hddl.ExplainStatus.NOT_EXPLAINED and ":goal" in r.message
    assert r.prefix == 4 and r.unexplained is None
    r = hddl.explain(PO, problem, trace, goal=False)
    assert r.explained
    assert r.problem is not None and r.problem.goal is None
    assert r.plan is not None and hddl.verify(PO, r.problem, r.plan).ok


def test_input_forms_and_case() -> None:
    state = STATE.replace("(holds alex dish) (free bob)", "(on-table dish) (free bob)")
    forms: list[object] = [
        ["(pick-up bob dish)", "(deliver bob dish)"],
        [("PICK-UP", ("Bob", "DISH")), ("deliver", ["bob", "dish"])],
        "==>\n0 pick-up bob dish\n1 deliver bob dish\n<==\n",
        hddl.Plan((hddl.PlanStep(0, "pick-up", ("bob", "dish")), hddl.PlanStep(1, "deliver", ("bob", "dish")))),
    ]
    for f in forms:
        r = hddl.explain(HANDOVER, state, f)  # type: ignore[arg-type]
        assert r.explained, (f, r.message)
        assert r.plan is not None and r.plan.actions[0] == ("pick-up", ("bob", "dish"))


@pytest.mark.parametrize(
    ("actions", "needle"),
    [
        (["(fly bob dish)"], "names no action"),
        (["(deliver bob)"], "passes 1 argument"),
        (["(deliver bob plate)"], "undeclared object 'plate'"),
        ("0 deliver bob dish", "==>"),
        (["()"], "empty"),
    ],
)
def test_bad_actions_are_errors(actions: object, needle: str) -> None:
    r = hddl.explain(HANDOVER, STATE, actions)  # type: ignore[arg-type]
    assert r.status is hddl.ExplainStatus.ERROR
    assert needle in r.message
    assert r.diagnostics and r.diagnostics[0].severity is hddl.Severity.ERROR


def test_bad_domain_is_an_error() -> None:
    r = hddl.explain("(define (domain", STATE, [])
    assert r.status is hddl.ExplainStatus.ERROR and "1:" in r.message
    r = hddl.explain(HANDOVER, STATE, [], roots="nonsense")
    assert r.status is hddl.ExplainStatus.ERROR and "root-task mode" in r.message


def test_node_budget() -> None:
    trace = ["(fetch x)", "(fetch y)", "(bring y)", "(bring x)"]
    r = hddl.explain(PO, PO_P, trace, max_nodes=2)
    assert r.status is hddl.ExplainStatus.TIMEOUT and "node budget of 2" in r.message
    assert [d.code for d in r.diagnostics] == ["H933"]
    assert hddl.explain(PO, PO_P, trace, max_nodes=10_000).explained
    # no deadline: the node budget alone decides (the same verdict under any load)
    r = hddl.explain(PO, PO_P, trace, max_nodes=2, timeout=None)
    assert r.status is hddl.ExplainStatus.TIMEOUT and "node budget of 2" in r.message
    assert hddl.explain(PO, PO_P, trace, max_nodes=10_000, timeout=None).explained


# ---------------------------------------------------------------------------- CLI


def _check(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    parser = argparse.ArgumentParser(prog="hddl check")
    check_command.add_arguments(parser)
    code = check_command.run(parser.parse_args(list(argv)))
    out, err = capsys.readouterr()
    return code, out + err


@pytest.fixture
def files(tmp_path: Path) -> dict[str, str]:
    out = {}
    for name, text in {
        "d.hddl": HANDOVER,
        "p.hddl": HANDOVER_P,
        "bad.plan": "==>\n0 drop-off alex dish\n1 pick-up bob dish\n2 deliver bob dish\n<==\n",
        "good.plan": "==>\n0 pick-up bob dish\n1 deliver bob dish\n<==\n",
    }.items():
        (tmp_path / name).write_text(text)
        out[name] = str(tmp_path / name)
    (tmp_path / "s.hddl").write_text(STATE.replace("(holds alex dish) (free bob)", "(on-table dish) (free bob)"))
    out["s.hddl"] = str(tmp_path / "s.hddl")
    return out


def test_cli_explain(capsys: pytest.CaptureFixture[str], files: dict[str, str]) -> None:
    code, out = _check(capsys, files["d.hddl"], files["p.hddl"], "--explain", files["bad.plan"])
    assert code == 1
    assert f"{files['bad.plan']}:2:1: error[H931]" in out
    assert "m-take of (take bob dish) expected (pick-up bob dish)" in out
    code, out = _check(capsys, files["d.hddl"], files["s.hddl"], "--explain", files["good.plan"])
    assert code == 0, out
    assert "info[H932]" in out and "(serve bob dish)" in out
    code, out = _check(capsys, files["d.hddl"], "--explain", files["good.plan"])
    assert code == 2 and "--explain needs a PROBLEM" in out
    code, out = _check(capsys, files["d.hddl"], files["p.hddl"], "--explain", files["good.plan"] + ".missing")
    assert code == 2 and "does not exist" in out


def test_cli_insert(capsys: pytest.CaptureFixture[str], files: dict[str, str]) -> None:
    r = hddl.plan(HANDOVER, HANDOVER_P, insertion=True)
    assert r.plan is not None
    plan = Path(files["d.hddl"]).parent / "ins.plan"
    plan.write_text(hddl.write_plan(r.plan))
    code, out = _check(capsys, files["d.hddl"], files["p.hddl"], "--plan", str(plan), "--insert")
    assert code == 0 and "info[H930]" in out, out
    code, out = _check(capsys, files["d.hddl"], files["p.hddl"], "--plan", str(plan))
    assert code == 1 and "error[H917]" in out
    code, out = _check(capsys, files["d.hddl"], files["p.hddl"], "--insert")
    assert code == 2 and "--insert needs --plan" in out


# ---------------------------------------------------------------------------- IPC 2020


def _feature_tests() -> Path:
    return require_corpora() / "ipc2020" / "tests" / "ipc2020-feature-tests"


_REFERENCE = ["empty-methods-empty-plan.plan", "forall.plan", "only-primitive.plan", "sortof.hddl"]


def _stripped(plan: hddl.Plan) -> str:
    """The plan's primitive lines only: what a demonstration's trace looks like."""
    return hddl.write_plan(hddl.Plan(plan.steps))


@pytest.mark.corpus
def test_reference_plan_list_is_complete() -> None:
    assert sorted(p.name for p in (_feature_tests() / "plans").iterdir()) == sorted(_REFERENCE)


@pytest.mark.corpus
@pytest.mark.parametrize("plan_name", _REFERENCE)
def test_reference_plans_stripped_are_explained(plan_name: str) -> None:
    base = _feature_tests()
    name = plan_name.rsplit(".", 1)[0]
    d = hddl.parse_domain(base / f"{name}-domain.hddl")
    p = hddl.parse_problem(base / f"{name}.hddl")
    reference = hddl.parse_plan(base / "plans" / plan_name)
    r = hddl.explain(d, p, _stripped(reference), max_nodes=50_000)
    assert r.explained, r.message
    assert r.plan is not None and r.problem is p
    assert r.plan.actions == reference.actions
    report = hddl.verify(d, p, r.plan)
    assert report.ok and report.errors == [] and report.warnings == [], report.to_text()
    assert "H907" not in report.codes()  # the decomposition was there and was checked


_IPC = [
    ("partial-order/Transport", "domain.hddl", "pfile01.hddl"),
    ("partial-order/Satellite", "domain.hddl", "2obs-1sat-1mod.hddl"),
    ("partial-order/UM-Translog", "domain.hddl", "02-A-Airplane.hddl"),
    ("total-order/Depots", "domain.hddl", "p01.hddl"),
    ("total-order/Blocksworld-GTOHP", "domain.hddl", "p01.hddl"),
]


@pytest.mark.corpus
@pytest.mark.parametrize(("folder", "domain", "problem"), _IPC, ids=[f"{p[0]}/{p[2]}" for p in _IPC])
def test_planner_plans_stripped_are_explained(folder: str, domain: str, problem: str) -> None:
    base = require_corpora() / "ipc2020" / folder
    d, p = hddl.parse_domain(base / domain), hddl.parse_problem(base / problem)
    solved = hddl.plan(d, p, timeout=None, max_nodes=BUDGET, search="gbfs")
    assert solved.plan is not None, solved.message
    r = hddl.explain(d, p, _stripped(solved.plan), max_nodes=200_000)
    assert r.explained, r.message
    assert r.plan is not None and r.plan.actions == solved.plan.actions
    assert hddl.verify(d, p, r.plan).ok
    # swapping two different neighbours: explained only if the swapped plan still verifies
    steps = list(solved.plan.steps)
    for a, b in itertools.pairwise(range(len(steps))):
        if (steps[a].name, steps[a].args) == (steps[b].name, steps[b].args):
            continue
        swapped = list(steps)
        swapped[a], swapped[b] = swapped[b], swapped[a]
        r2 = hddl.explain(d, p, [(s.name, s.args) for s in swapped], max_nodes=200_000)
        assert r2.status is not hddl.ExplainStatus.ERROR
        if r2.explained:
            assert r2.plan is not None and hddl.verify(d, p, r2.plan).ok
        else:
            assert r2.status is hddl.ExplainStatus.NOT_EXPLAINED
            assert r2.prefix <= b and r2.unexplained is not None
        break


# ---------------------------------------------------------------------------- properties


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_random_problem(), st.randoms(use_true_random=False))
def test_random_plans_stripped_are_explained_and_shuffles_agree_with_verify(
    pair: tuple[str, str], rnd: random.Random
) -> None:
    dom, prob = pair
    solved = hddl.plan(dom, prob, search="dfs")
    if not solved.solved:
        return
    assert solved.plan is not None
    r = hddl.explain(dom, prob, _stripped(solved.plan))
    assert r.explained, r.message
    assert r.plan is not None and hddl.verify(dom, prob, r.plan).ok
    # any permutation: when explain says it is explained, its decomposition verifies; when
    # not, the prefix and the first unexplained action are consistent
    steps = [(s.name, s.args) for s in solved.plan.steps]
    rnd.shuffle(steps)
    r2 = hddl.explain(dom, prob, steps)
    assert r2.status in (hddl.ExplainStatus.EXPLAINED, hddl.ExplainStatus.NOT_EXPLAINED)
    if r2.explained:
        assert r2.plan is not None and hddl.verify(dom, prob, r2.plan).ok
    else:
        assert 0 <= r2.prefix <= len(steps)
        assert (r2.unexplained is None) == (r2.prefix == len(steps))


def test_readme_notebook_snippet_runs(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's notebook block, exactly as written."""
    root = Path(__file__).resolve().parent.parent
    text = (root / "README.md").read_text()
    block = text.split("## In a notebook", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    assert "hddl.explain(" in block and "insertion=True" in block and "hddl.coverage(" in block
    monkeypatch.chdir(root)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "ExplainStatus.EXPLAINED ('(make-on-table C)', '(make-on B C)', '(make-on A B)')" in out
    assert "\n()\n" in out


_ROOT = Path(__file__).resolve().parent.parent
_TRACES = sorted(p.relative_to(_ROOT).as_posix() for p in (_ROOT / "examples").glob("*/demos/*/*/trace.json"))


@pytest.mark.parametrize("trace_path", _TRACES)
def test_example_demonstrations_are_explained_from_their_trace(trace_path: str) -> None:
    """The examples' demonstrations, as the learning loop sees them: trace.json's state and
    steps, the example's reference domain, root tasks as the network."""
    import json

    trace = json.loads((_ROOT / trace_path).read_text())
    family = trace_path.split("/")[1]
    domain = hddl.parse_domain(_ROOT / "examples" / family / "domain.hddl")
    steps = [(s["action"], s["args"]) for s in trace["steps"]]
    r = hddl.explain(domain, trace, steps, max_nodes=100_000)
    assert r.explained, r.message
    assert r.problem is not None and r.plan is not None and r.roots
    report = hddl.verify(domain, r.problem, r.plan)
    assert report.ok, report.to_text()
    # dropping the last action leaves a prefix the hierarchy cannot end with (or a shorter
    # explanation); it is never an error
    if len(steps) > 1:
        r2 = hddl.explain(domain, trace, steps[:-1], max_nodes=100_000)
        assert r2.status in (hddl.ExplainStatus.EXPLAINED, hddl.ExplainStatus.NOT_EXPLAINED)
        if not r2.explained:
            assert r2.prefix == len(steps) - 1 and r2.unexplained is None


def test_trace_state_mapping_errors() -> None:
    r = hddl.explain(HANDOVER, {"objects": ["alex"], "initial_state": []}, [])
    assert r.status is hddl.ExplainStatus.ERROR and "initial state" in r.message
    r = hddl.explain(HANDOVER, {"objects": {"alex": "agent"}, "initial_state": ["()"]}, [])
    assert r.status is hddl.ExplainStatus.ERROR and "empty atom" in r.message


def test_cli_explain_skipped_on_invalid_domain(capsys: pytest.CaptureFixture[str], files: dict[str, str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.hddl"
    bad.write_text(HANDOVER.replace("(holds ?a ?i)\n", "(holds ?a ?zz)\n", 1))
    code, out = _check(capsys, str(bad), files["p.hddl"], "--explain", files["good.plan"])
    assert code == 1
    assert "H704" in out and "not explained because the domain or problem has errors" in out
