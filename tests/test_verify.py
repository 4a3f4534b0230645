"""The plan verifier: valid plans pass, mutated plans are rejected with a located reason."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from budgets import BUDGET
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from conftest import require_corpora
from hddl.ast import Decomposition, Plan, PlanStep

FIXTURES = Path(__file__).parent / "fixtures" / "verify"
DOMAIN = hddl.parse_domain(FIXTURES / "parcels-domain.hddl")
PROBLEM = hddl.parse_problem(FIXTURES / "parcels-problem.hddl")
PLAN_TEXT = (FIXTURES / "parcels.plan").read_text()


def _lines(text: str) -> list[str]:
    return text.split("\n")


def _replace(old: str, new: str) -> str:
    assert old in PLAN_TEXT, old
    return PLAN_TEXT.replace(old, new, 1)


def _line_of(text: str, content: str) -> int:
    """1-based number of the line holding ``content``."""
    for i, line in enumerate(_lines(text), 1):
        if content in line:
            return i
    raise AssertionError(content)


def test_fixture_plan_verifies() -> None:
    report = hddl.verify(DOMAIN, PROBLEM, PLAN_TEXT)
    assert report.ok, report.to_text()
    assert report.diagnostics == []


def test_plan_file_path_and_ast_verify() -> None:
    assert hddl.verify(DOMAIN, PROBLEM, FIXTURES / "parcels.plan").ok
    assert hddl.verify(DOMAIN, PROBLEM, str(FIXTURES / "parcels.plan")).ok
    assert hddl.verify(DOMAIN, PROBLEM, hddl.parse_plan(PLAN_TEXT)).ok


# each mutation: (id, mutated text, expected code, text of the line the error must point at)
MUTATIONS: list[tuple[str, str, str, str]] = [
    (
        "swapped-actions",
        _replace("3 drive t1 b c\n4 unload p2 t1 c", "4 unload p2 t1 c\n3 drive t1 b c"),
        "H905",
        "4 unload p2 t1 c",
    ),
    ("unknown-method", _replace("10 get-to t1 a -> m-get-to-here", "10 get-to t1 a -> m-teleport"), "H910", "10 get-to"),
    (
        "method-of-another-task",
        _replace("8 deliver p1 c -> m-deliver 10", "8 deliver p1 c -> m-deliver-two 10"),
        "H912",
        "8 deliver p1 c",
    ),
    (
        "method-needs-other-subtasks",
        _replace("12 get-to t1 b -> m-get-to-drive 1", "12 get-to t1 b -> m-get-to-here 1"),
        "H915",
        "12 get-to",
    ),
    ("missing-subtask", _replace("m-deliver 10 0 11 5", "m-deliver 10 0 11"), "H915", "8 deliver p1 c"),
    ("orphan-after-missing-subtask", _replace("m-deliver 10 0 11 5", "m-deliver 10 0 11"), "H917", "5 unload p1"),
    ("unknown-id", _replace("m-deliver-two 8 9", "m-deliver-two 8 99"), "H909", "7 deliver-two"),
    ("duplicate-id", _replace("m-deliver-two 8 9", "m-deliver-two 8 8"), "H916", "7 deliver-two"),
    ("duplicate-root", _replace("root 7 6", "root 7 6 7"), "H916", "root 7 6 7"),
    ("wrong-step-arguments", _replace("0 load p1 t1 a", "0 load p1 t1 b"), "H905", "0 load p1 t1 b"),
    ("wrong-arity", _replace("0 load p1 t1 a", "0 load p1 t1"), "H902", "0 load p1 t1"),
    ("unknown-object", _replace("0 load p1 t1 a", "0 load p9 t1 a"), "H903", "0 load p9"),
    ("wrong-type", _replace("0 load p1 t1 a", "0 load t1 t1 a"), "H904", "0 load t1 t1 a"),
    ("unknown-action", _replace("6 sign t1", "6 fly t1"), "H901", "6 fly t1"),
    (
        "child-with-other-arguments",
        _replace("13 get-to t1 c -> m-get-to-drive 3", "13 get-to t1 c -> m-get-to-drive 1"),
        "H915",
        "13 get-to",
    ),
    (
        "head-arity",
        _replace("10 get-to t1 a -> m-get-to-here", "10 get-to t1 a a -> m-get-to-here"),
        "H913",
        "10 get-to",
    ),
    ("root-ordering", _replace("0 load p1 t1 a", "6 sign t1\n0 load p1 t1 a").replace("\n6 sign t1\nroot", "\nroot"), "H920", "root 7 6"),
    ("roots-do-not-match", _replace("root 7 6", "root 7"), "H919", "root 7"),
    ("goal-not-reached", _replace("6 sign t1\n", "").replace("root 7 6", "root 7"), "H906", "(:goal"),
    ("step-outside-decomposition", _replace("6 sign t1\n", "6 sign t1\n14 sign t1\n"), "H917", "14 sign t1"),
    ("self-subtask", _replace("11 get-to t1 c -> m-get-to-here", "11 get-to t1 c -> m-get-to-here 11"), "H918", "11 get-to"),
    (
        "decomposition-of-an-action",
        _replace("10 get-to t1 a -> m-get-to-here", "10 drive t1 a -> m-get-to-here"),
        "H911",
        "10 drive",
    ),
    ("garbage", "this is not a plan\n(at all)\n", "H021", "this is not a plan"),
    ("garbage-inside", _replace("3 drive t1 b c", "3 drive t1 b c\n%% garbage %%"), "H020", "%% garbage"),
    ("no-root-line", _replace("root 7 6\n", ""), "H922", "7 deliver-two"),
]


@pytest.mark.parametrize(("text", "code", "line"), [m[1:] for m in MUTATIONS], ids=[m[0] for m in MUTATIONS])
def test_mutated_plan_is_rejected_with_located_reason(text: str, code: str, line: str) -> None:
    report = hddl.verify(DOMAIN, PROBLEM, text)
    assert not report.ok
    found = [d for d in report.errors if d.code == code]
    assert found, report.to_text()
    d = found[0]
    assert d.span is not None and d.message
    source = PROBLEM_TEXT if line == "(:goal" else text
    assert d.span.line == _line_of(source, line), report.to_text()


PROBLEM_TEXT = (FIXTURES / "parcels-problem.hddl").read_text()


def test_goal_failure_names_the_false_atoms() -> None:
    text = _replace("6 sign t1\n", "").replace("root 7 6", "root 7")
    d = next(d for d in hddl.verify(DOMAIN, PROBLEM, text).errors if d.code == "H906")
    assert "(signed t1)" in d.message and "parcel-at" not in d.message


def test_precondition_failure_names_the_false_atoms() -> None:
    text = _replace("0 load p1 t1 a", "0 load p1 t1 b")
    d = next(d for d in hddl.verify(DOMAIN, PROBLEM, text).errors if d.code == "H905")
    assert "(at t1 b)" in d.message and "(parcel-at p1 b)" in d.message
    infos = hddl.verify(DOMAIN, PROBLEM, text).infos
    assert [i.code for i in infos] == ["H923"]


def test_plan_without_decomposition_checks_executability_only() -> None:
    steps = "\n".join(_lines(PLAN_TEXT)[1:8])
    report = hddl.verify(DOMAIN, PROBLEM, f"==>\n{steps}\n<==\n")
    assert report.ok, report.to_text()
    assert report.codes() == ["H907"]
    bad = hddl.verify(DOMAIN, PROBLEM, "==>\n0 load p1 t1 a\n<==\n")
    assert [d.code for d in bad.errors] == ["H906"]


def test_alternative_refinement_verifies() -> None:
    # get-to t1 b through m-get-to-far: drive a b, then the empty m-get-to-here at b
    text = _replace("12 get-to t1 b -> m-get-to-drive 1", "12 get-to t1 b -> m-get-to-far 1 14\n14 get-to t1 b -> m-get-to-here")
    assert hddl.verify(DOMAIN, PROBLEM, text).ok


def test_empty_method_precondition_may_hold_anywhere_in_its_window() -> None:
    # 11 (get-to t1 c, no subtasks) sits between load p1 (step 0) and unload p1 (step 5):
    # (at t1 c) holds only from step 4 on, which PANDA accepts
    report = hddl.verify(DOMAIN, PROBLEM, PLAN_TEXT)
    assert report.ok


def test_swapping_decomposition_children_order_is_irrelevant() -> None:
    text = _replace("m-deliver 10 0 11 5", "m-deliver 5 11 0 10")
    assert hddl.verify(DOMAIN, PROBLEM, text).ok


_METHOD_PRE = """(define (domain mp) (:requirements :hierarchy :negative-preconditions :method-preconditions)
  (:predicates (p) (q))
  (:task t :parameters ()) (:task e :parameters ())
  (:method m :parameters () :task (t) :precondition (p) :ordered-subtasks (and (e) (a)))
  (:method m-e :parameters () :task (e) :precondition (q) :subtasks ())
  (:action a :parameters () :effect (q))
  (:action set-p :parameters () :effect (p)))"""


@pytest.mark.parametrize(
    ("init", "ok", "line"),
    [("(p) (q)", True, None), ("(q)", False, "2 t"), ("(p)", False, "3 e")],
    ids=["holds", "method-precondition", "empty-method-precondition"],
)
def test_method_preconditions(init: str, ok: bool, line: str | None) -> None:
    domain = hddl.parse_domain(_METHOD_PRE)
    problem = hddl.parse_problem(f"(define (problem q) (:domain mp) (:htn :subtasks (t)) (:init {init}))")
    text = "==>\n1 a\nroot 2\n2 t -> m 3 1\n3 e -> m-e\n<==\n"
    report = hddl.verify(domain, problem, text)
    assert report.ok is ok, report.to_text()
    if line is not None:
        d = next(d for d in report.errors if d.code == "H921")
        assert d.span is not None and d.span.line == _line_of(text, line)


def test_method_precondition_must_hold_before_first_step() -> None:
    domain = hddl.parse_domain(_METHOD_PRE)
    problem = hddl.parse_problem("(define (problem q) (:domain mp) (:htn :ordered-subtasks (and (set-p) (t))) (:init (q)))")
    good = "==>\n0 set-p\n1 a\nroot 0 2\n2 t -> m 3 1\n3 e -> m-e\n<==\n"
    assert hddl.verify(domain, problem, good).ok
    # the precondition (p) of m is made true only after m's first step
    problem2 = hddl.parse_problem("(define (problem q) (:domain mp) (:htn :subtasks (and (x (set-p)) (y (t)))) (:init (q)))")
    late = "==>\n1 a\n0 set-p\nroot 0 2\n2 t -> m 3 1\n3 e -> m-e\n<==\n"
    report = hddl.verify(domain, problem2, late)
    assert [d.code for d in report.errors] == ["H921"]


def test_free_method_variable_is_existential() -> None:
    domain = hddl.parse_domain(
        """(define (domain fv) (:requirements :hierarchy :typing :method-preconditions)
      (:types thing) (:predicates (mark ?x - thing))
      (:task t :parameters ())
      (:method m :parameters (?x - thing) :task (t) :precondition (mark ?x) :subtasks (a))
      (:action a :parameters ()))"""
    )
    plan = "==>\n0 a\nroot 1\n1 t -> m 0\n<==\n"
    yes = hddl.parse_problem("(define (problem q) (:domain fv) (:objects o1 o2 - thing) (:htn :subtasks (t)) (:init (mark o2)))")
    no = hddl.parse_problem("(define (problem q) (:domain fv) (:objects o1 o2 - thing) (:htn :subtasks (t)) (:init))")
    assert hddl.verify(domain, yes, plan).ok
    assert [d.code for d in hddl.verify(domain, no, plan).errors] == ["H921"]


def test_conditional_effects_and_delete_before_add() -> None:
    domain = hddl.parse_domain(
        """(define (domain ce) (:requirements :conditional-effects :negative-preconditions)
      (:predicates (p) (q) (r))
      (:action flip :parameters () :effect (and (when (p) (q)) (when (not (p)) (r)) (not (p)) (p)))
      (:action need-q :parameters () :precondition (and (q) (p) (not (r)))))"""
    )
    problem = hddl.parse_problem("(define (problem x) (:domain ce) (:init (p)))")
    assert hddl.verify(domain, problem, "==>\n0 flip\n1 need-q\n<==\n").ok
    problem2 = hddl.parse_problem("(define (problem x) (:domain ce) (:init))")
    report = hddl.verify(domain, problem2, "==>\n0 flip\n1 need-q\n<==\n")
    assert [d.code for d in report.errors] == ["H905"]
    assert "(q)" in report.errors[0].message and "(not (r))" in report.errors[0].message


def test_ast_plan_without_spans_still_reports() -> None:
    plan = Plan(
        steps=(PlanStep(0, "sign", ("t1",)),),
        roots=(1,),
        decompositions=(Decomposition(1, "deliver", ("p1", "c"), "m-deliver", (0,)),),
    )
    report = hddl.verify(DOMAIN, PROBLEM, plan)
    assert {"H915", "H919", "H906"} <= set(report.codes())


def test_duplicate_ids_in_an_ast_plan() -> None:
    plan = Plan(steps=(PlanStep(0, "sign", ("t1",)), PlanStep(0, "sign", ("t1",))), roots=(0,))
    assert "H908" in hddl.verify(DOMAIN, PROBLEM, plan).codes()


def test_report_renders_with_snippets() -> None:
    text = _replace("0 load p1 t1 a", "0 load p1 t1 b")
    out = hddl.verify(DOMAIN, PROBLEM, text).to_text()
    assert "0 load p1 t1 b" in out and "^" in out


def _steps_and_rest() -> tuple[list[str], list[str]]:
    lines = [x for x in _lines(PLAN_TEXT) if x.strip()]
    steps = [x for x in lines[1:] if "->" not in x and not x.startswith(("root", "<=="))]
    rest = [x for x in lines[1:] if x not in steps]
    return steps, rest


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.permutations(range(7)))
def test_reordered_steps_are_accepted_only_if_valid(order: list[int]) -> None:
    """Any order of the primitive lines either verifies or fails with located errors; the
    original order verifies, and the verifier never raises."""
    steps, rest = _steps_and_rest()
    text = "==>\n" + "\n".join([steps[i] for i in order] + rest) + "\n"
    report = hddl.verify(DOMAIN, PROBLEM, text)
    if list(order) == list(range(7)):
        assert report.ok
    for d in report.errors:
        assert d.span is not None and d.span.line >= 1


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 15), min_size=1, max_size=4, unique=True))
def test_dropped_lines_never_crash(drop: list[int]) -> None:
    lines = _lines(PLAN_TEXT)
    kept = [x for i, x in enumerate(lines) if i not in drop]
    report = hddl.verify(DOMAIN, PROBLEM, "\n".join(kept))
    for d in report.errors:
        assert d.span is not None


# ---------------------------------------------------------------------------- IPC 2020 plans


def _feature_tests() -> Path:
    return require_corpora() / "ipc2020" / "tests" / "ipc2020-feature-tests"


_REFERENCE = ["empty-methods-empty-plan.plan", "forall.plan", "only-primitive.plan", "sortof.hddl"]


def _pair(plan_name: str) -> tuple[hddl.Domain, hddl.Problem]:
    base = _feature_tests()
    name = plan_name.rsplit(".", 1)[0]
    return hddl.parse_domain(base / f"{name}-domain.hddl"), hddl.parse_problem(base / f"{name}.hddl")


@pytest.mark.corpus
def test_reference_plan_list_is_complete() -> None:
    assert sorted(p.name for p in (_feature_tests() / "plans").iterdir()) == sorted(_REFERENCE)


@pytest.mark.corpus
@pytest.mark.parametrize("plan_name", _REFERENCE)
def test_reference_plans_verify(plan_name: str) -> None:
    domain, problem = _pair(plan_name)
    report = hddl.verify(domain, problem, _feature_tests() / "plans" / plan_name)
    assert report.ok, report.to_text()
    assert report.errors == [] and report.warnings == []


_REFERENCE_MUTATIONS = [
    ("forall.plan", "0 task1 -> donothing 1", "0 task1 -> donothing 2", "H909"),
    ("forall.plan", "0 task1 -> donothing 1", "0 task1 -> nothing 1", "H910"),
    ("forall.plan", "0 task1 -> donothing 1", "0 task1 -> donothing", "H915"),
    ("forall.plan", "0 task1 -> donothing 1", "0 task1 -> donothing 1 1", "H916"),
    ("forall.plan", "1 noop", "1 noop extra", "H902"),
    ("forall.plan", "root 0", "root 1", "H919"),
    ("sortof.hddl", "1 noop a", "1 noop b", "H924"),
    ("sortof.hddl", "1 noop a", "1 noop z", "H903"),
    ("only-primitive.plan", "0 noop", "0 noop\n1 noop", "H917"),
    ("empty-methods-empty-plan.plan", "0 task1 -> donothing", "0 task1 -> donothing 0", "H918"),
    ("empty-methods-empty-plan.plan", "==>", "==> garbage", "H021"),
]


@pytest.mark.corpus
@pytest.mark.parametrize(
    ("plan_name", "old", "new", "code"),
    _REFERENCE_MUTATIONS,
    ids=[f"{m[0].split('.')[0]}-{m[3]}" for m in _REFERENCE_MUTATIONS],
)
def test_mutated_reference_plans_are_rejected(plan_name: str, old: str, new: str, code: str) -> None:
    domain, problem = _pair(plan_name)
    text = (_feature_tests() / "plans" / plan_name).read_text()
    assert old in text
    mutated = text.replace(old, new, 1)
    report = hddl.verify(domain, problem, mutated)
    assert not report.ok
    found = [d for d in report.errors if d.code == code]
    assert found, report.to_text()
    assert found[0].span is not None


# ---------------------------------------------------------------------------- planner output

_IPC_PAIRS = [
    ("partial-order/Transport", "domain.hddl", "pfile01.hddl"),
    ("partial-order/Satellite", "domain.hddl", "2obs-1sat-1mod.hddl"),
    ("partial-order/UM-Translog", "domain.hddl", "02-A-Airplane.hddl"),
    ("total-order/Depots", "domain.hddl", "p01.hddl"),
]


def _ipc(folder: str, domain: str, problem: str) -> tuple[hddl.Domain, hddl.Problem]:
    base = require_corpora() / "ipc2020" / folder
    return hddl.parse_domain(base / domain), hddl.parse_problem(base / problem)


@pytest.mark.corpus
@pytest.mark.parametrize(("folder", "domain", "problem"), _IPC_PAIRS, ids=[f"{p[0]}/{p[2]}" for p in _IPC_PAIRS])
def test_planner_plans_verify_and_their_mutations_do_not(folder: str, domain: str, problem: str) -> None:
    d, p = _ipc(folder, domain, problem)
    result = hddl.plan(d, p, timeout=None, max_nodes=BUDGET)
    assert result.plan is not None, result.message
    text = hddl.write_plan(result.plan)
    assert hddl.verify(d, p, text).ok
    lines = text.split("\n")
    steps = [i for i, x in enumerate(lines) if x and x[0].isdigit() and "->" not in x]
    # swapping two consecutive steps with different actions breaks executability or an ordering
    swaps = 0
    for a, b in itertools.pairwise(steps):
        if lines[a].split()[1:] == lines[b].split()[1:]:
            continue
        mutated = list(lines)
        mutated[a], mutated[b] = mutated[b], mutated[a]
        report = hddl.verify(d, p, "\n".join(mutated))
        if report.ok:
            continue  # independent steps of a partial order may be swapped
        assert {"H905", "H920", "H906", "H921"} & set(report.codes()), report.to_text()
        assert all(x.span is not None for x in report.errors)
        swaps += 1
    assert swaps >= 1
    # a wrong method name on the first decomposition line
    first = next(i for i, x in enumerate(lines) if "->" in x)
    head, _, rest = lines[first].partition("->")
    words = rest.split()
    mutated = list(lines)
    mutated[first] = f"{head}-> {words[0]}-wrong {' '.join(words[1:])}"
    report = hddl.verify(d, p, "\n".join(mutated))
    assert [x.code for x in report.errors] == ["H910"]
    assert report.errors[0].span is not None and report.errors[0].span.line == first + 1


def test_panda_top_task_stands_for_the_initial_network() -> None:
    text = _replace("root 7 6", "root 20\n20 __top -> __top_method 7 6")
    report = hddl.verify(DOMAIN, PROBLEM, text)
    assert report.ok, report.to_text()


def test_missing_plan_file() -> None:
    report = hddl.verify(DOMAIN, PROBLEM, str(FIXTURES / "no-such.plan"))
    assert [d.code for d in report.errors] == ["H900"] and "no such plan file" in report.errors[0].message


def test_domain_and_problem_as_paths() -> None:
    report = hddl.verify(FIXTURES / "parcels-domain.hddl", str(FIXTURES / "parcels-problem.hddl"), PLAN_TEXT)
    assert report.ok, report.to_text()
    broken = hddl.verify("(define (domain d) (:predicates (p)", PROBLEM, PLAN_TEXT)
    assert not broken.ok and broken.errors[0].span is not None


# ------------------------------------------------------------------ issue 12: ids matched by task, arguments, ordering

KITCHEN = """(define (domain kitchen)
  (:requirements :typing :hierarchy :negative-preconditions)
  (:types dish ingredient num)
  (:predicates (recipe ?d - dish ?i1 - ingredient ?n1 - num ?i2 - ingredient ?n2 - num) (has ?i - ingredient ?n - num) (served ?d - dish))
  (:task t-serve-dish :parameters (?d - dish))
  (:task t-fulfill_ingredient :parameters (?i - ingredient ?n - num))
  (:method m-serve-dish
    :parameters (?d - dish ?i1 - ingredient ?n1 - num ?i2 - ingredient ?n2 - num)
    :task (t-serve-dish ?d)
    :precondition (recipe ?d ?i1 ?n1 ?i2 ?n2)
    :subtasks (and (t1 (t-fulfill_ingredient ?i1 ?n1)) (t2 (t-fulfill_ingredient ?i2 ?n2)) (t3 (serve ?d)))
    :ordering (and (< t1 t3) (< t2 t3)))
  (:method m-fulfill
    :parameters (?i - ingredient ?n - num)
    :task (t-fulfill_ingredient ?i ?n)
    :subtasks (and (fetch ?i ?n)))
  (:action fetch :parameters (?i - ingredient ?n - num) :effect (has ?i ?n))
  (:action serve :parameters (?d - dish) :effect (served ?d)))
"""
KITCHEN_PROBLEM = """(define (problem p) (:domain kitchen)
  (:objects soup1 - dish tomato onion - ingredient n0 n1 - num)
  (:htn :subtasks (and (t-serve-dish soup1)))
  (:init (recipe soup1 tomato n0 onion n1)))
"""
# PANDA's plan lists the method's *second* subtask first (the m-serve-dish line)
SERVE_PLAN = """==>
1 fetch onion n1
2 fetch tomato n0
3 serve soup1
root 10
10 t-serve-dish soup1 -> m-serve-dish 13 11 3
11 t-fulfill_ingredient tomato n0 -> m-fulfill 2
13 t-fulfill_ingredient onion n1 -> m-fulfill 1
<==
"""


def test_same_named_subtasks_listed_in_the_other_order_verify() -> None:
    """Two same-named subtasks listed in the other order: matched by task, arguments and the
    method's precondition, as PANDA's verifier does, not by position."""
    d, p = hddl.parse_domain(KITCHEN), hddl.parse_problem(KITCHEN_PROBLEM)
    report = hddl.verify(d, p, SERVE_PLAN)
    assert report.ok, report.to_text()
    # in the listed order too
    assert hddl.verify(d, p, SERVE_PLAN.replace("m-serve-dish 13 11 3", "m-serve-dish 11 13 3")).ok


def test_same_named_subtasks_still_rejected_when_no_matching_fits() -> None:
    d, p = hddl.parse_domain(KITCHEN), hddl.parse_problem(KITCHEN_PROBLEM.replace("tomato n0 onion n1)", "tomato n1 onion n0)"))
    report = hddl.verify(d, p, SERVE_PLAN)
    assert report.codes() == ["H921"], report.to_text()


# ------------------------------------------------------------------ issue 12: wide methods

def _wide(n: int, ordered: bool) -> tuple[hddl.Domain, hddl.Problem, str]:
    subs = " ".join(f"(t{i} (a o{i % 3}))" for i in range(n))
    if ordered:
        net = f":ordered-subtasks (and {subs})"
    else:  # a chain written as pairs, most of them redundant
        pairs = " ".join(f"(< t{i} t{i + 1})" for i in range(n - 1)) + " (< t0 t2)"
        net = f":subtasks (and {subs}) :ordering (and {pairs})"
    d = hddl.parse_domain(f"""(define (domain w) (:requirements :hierarchy)
      (:predicates (p ?x)) (:task t :parameters ())
      (:method m :parameters () :task (t) :precondition (and) {net})
      (:action a :parameters (?x) :effect (p ?x)))""")
    p = hddl.parse_problem("(define (problem q) (:domain w) (:objects o0 o1 o2) (:htn :ordered-subtasks (t)) (:init))")
    steps = "".join(f"{i + 1} a o{i % 3}\n" for i in range(n))
    children = " ".join(str(i + 1) for i in range(n))
    return d, p, f"==>\n{steps}root 0\n0 t -> m {children}\n<==\n"


@pytest.mark.parametrize("ordered", [True, False], ids=["ordered", "partial-order"])
def test_a_method_with_thousands_of_subtasks(ordered: bool) -> None:
    """2,500 subtasks: more than Python's recursion limit, and a transitive ordering of 3
    million pairs; matched and checked without recursion, in time linear in the method's size
    (a recursive matcher raised RecursionError from 1,000 subtasks)."""
    d, p, plan = _wide(2_500, ordered)
    report = hddl.verify(d, p, plan)
    assert report.ok, report.to_text()[:2_000]
    # the first two steps swapped (same arguments would still fit: o0 and o1 differ)
    swapped = plan.replace("1 a o0\n2 a o1\n", "1 a o1\n2 a o0\n", 1)
    bad = hddl.verify(d, p, swapped)
    assert bad.codes() == ["H920"], bad.to_text()[:2_000]


def _deep(n: int) -> tuple[hddl.Domain, hddl.Problem, str]:
    d = hddl.parse_domain("""(define (domain r) (:requirements :hierarchy) (:predicates (p))
      (:task t :parameters ())
      (:method step :parameters () :task (t) :precondition (p) :ordered-subtasks (and (a) (t)))
      (:method stop :parameters () :task (t) :ordered-subtasks ())
      (:action a :parameters () :precondition (p) :effect (p)))""")
    p = hddl.parse_problem("(define (problem q) (:domain r) (:htn :ordered-subtasks (t)) (:init (p)))")
    steps = "".join(f"{i} a\n" for i in range(n))
    decs = "".join(f"{n + i} t -> step {i} {n + i + 1}\n" for i in range(n)) + f"{2 * n} t -> stop\n"
    return d, p, f"==>\n{steps}root {n}\n{decs}<==\n"


def test_a_decomposition_thousands_of_levels_deep() -> None:
    """1,500 nested decompositions (a recursive method's plan): walked without recursion and
    without a set of ancestors per level, which made memory quadratic in the depth (216 MB at
    3,000 levels, 57 MB at 1,500, out of memory at 100,000; now 5.5 MB at 1,500, linear). Memory,
    unlike time, does not depend on the machine's load."""
    import tracemalloc

    d, p, plan = _deep(1_500)
    parsed = hddl.parse_plan(plan)
    tracemalloc.start()
    try:
        report = hddl.verify(d, p, parsed)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert report.ok, report.to_text()[:2_000]
    assert peak < 25 * 2**20, f"{peak / 2**20:.0f} MB"
    bad = hddl.verify(d, p, plan.replace("3000 t -> stop", "3000 t -> step"))
    assert bad.codes() == ["H915"] and bad.errors[0].span is not None
    assert bad.errors[0].span.line == plan.splitlines().index("3000 t -> stop") + 1
