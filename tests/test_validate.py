"""hddl.validate as an API: input forms, never raising, reports for people and models."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from hddl.validation import decomposition_graph

FIXTURES = Path(__file__).parent / "fixtures" / "validate"

GOOD = """(define (domain d)
  (:requirements :typing :hierarchy)
  (:types block)
  (:predicates (clear ?x - block) (on ?x ?y - block))
  (:task move :parameters (?x ?y - block))
  (:method m-move :parameters (?x ?y - block) :task (move ?x ?y)
    :ordered-subtasks (and (stack ?x ?y)))
  (:action stack :parameters (?x ?y - block)
    :precondition (clear ?y) :effect (and (on ?x ?y) (not (clear ?y))))
)
"""

PROBLEM = """(define (problem p) (:domain d)
  (:objects a b - block)
  (:htn :ordered-subtasks (and (move a b)))
  (:init (clear b)))
"""

PLAN = """==>
0 stack a b
root 1
1 move a b -> m-move 0
<==
"""


def test_text_path_and_ast_give_the_same_findings(tmp_path: Path) -> None:
    bad = GOOD.replace("(clear ?y) :effect", "(clearr ?y) :effect")
    p = tmp_path / "d.hddl"
    p.write_text(bad)
    by_text = hddl.validate(bad)
    by_path = hddl.validate(p)
    by_str_path = hddl.validate(str(p))
    by_ast = hddl.validate(hddl.load(bad).node)
    assert by_text.codes() == by_path.codes() == by_str_path.codes() == by_ast.codes() == ["H114", "H606"]
    assert by_path.errors[0].span is not None and by_path.errors[0].span.file == str(p)
    assert str(p) in by_path.sources  # snippets work
    assert "clearr ?y" in by_path.to_text()


def test_clean_domain_problem_and_plan() -> None:
    r = hddl.validate(GOOD, PROBLEM, plan=PLAN)
    assert r.ok and not r.warnings, r.to_text()


def test_wrong_plan_is_reported_through_verify() -> None:
    wrong = PLAN.replace("0 stack a b", "0 stack b a").replace("1 move a b", "1 move b a")
    r = hddl.validate(GOOD, PROBLEM, plan=wrong)
    assert not r.ok
    assert any(c.startswith("H9") for c in r.codes()), r.to_text()


def test_never_raises_on_bad_input(tmp_path: Path) -> None:
    assert hddl.validate(tmp_path / "missing.hddl").codes() == ["H001"]
    assert not hddl.validate("").ok
    assert not hddl.validate("(define (domain").ok
    assert not hddl.validate(hddl.parse_problem(PROBLEM)).ok  # a problem where a domain belongs
    assert not hddl.validate(42).ok
    r = hddl.validate("(define (domain d) (:action a :parameters (?x) :precondition (p ?x)))", "(define (problem")
    assert {"H001", "H114"} <= set(r.codes()) or not r.ok


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(min_value=0, max_value=len(GOOD)), st.text(alphabet="()?-: abcx\n", max_size=8))
def test_mutated_domains_never_raise(pos: int, junk: str) -> None:
    text = GOOD[:pos] + junk + GOOD[pos:]
    report = hddl.validate(text, PROBLEM)  # must not raise
    # the validator's own stages never fail (a crash of the parser is reported as H999 "parser")
    assert all(d.code != "H999" or d.context == "parser" for d in report), report.to_text()


def test_internal_failure_becomes_h999(monkeypatch: pytest.MonkeyPatch) -> None:
    import hddl.validation as v

    def boom(*_: object) -> None:
        raise RuntimeError("kaputt")

    monkeypatch.setattr(v, "check_hierarchy", boom)
    r = hddl.validate(GOOD)
    assert [d.code for d in r.errors] == ["H999"] and "kaputt" in r.errors[0].message


def test_h999_near_miss() -> None:
    assert "H999" not in hddl.validate(GOOD).codes()


def test_strict_makes_unused_actions_errors() -> None:
    extra = GOOD.replace("\n)\n", "\n  (:action noop :parameters ())\n)\n")
    assert [d.severity for d in hddl.validate(extra) if d.code == "H601"] == [hddl.Severity.WARNING]
    assert [d.severity for d in hddl.validate(extra, strict=True) if d.code == "H601"] == [hddl.Severity.ERROR]


def test_prompt_groups_by_declaration() -> None:
    bad = GOOD.replace("(stack ?x ?y)))", "(stak ?x ?y) (stack ?x)))").replace("(clear ?y) :effect", "(clear ?z) :effect")
    r = hddl.validate(bad)
    text = r.to_prompt()
    assert "In method m-move:" in text and "In action stack:" in text
    assert "hint: did you mean 'stack'?" in text
    assert text.index("In method m-move:") < text.index("H115")
    for d in r.errors:
        assert d.context is not None and d.span is not None


def test_related_spans_point_at_declarations() -> None:
    r = hddl.validate(GOOD.replace("(stack ?x ?y)))", "(stack ?x)))"))
    [d] = r.errors
    assert d.code == "H202" and d.related and d.related[0].span.line == 8  # (:action stack


def test_case_insensitive_names() -> None:
    text = GOOD.replace("(stack ?x ?y)))", "(STACK ?x ?Y)))").replace("(on ?x ?y) (not", "(ON ?x ?y) (not")
    assert hddl.validate(text).ok


def test_supertype_argument_is_only_a_warning() -> None:
    text = GOOD.replace("(:types block)", "(:types block - thing)").replace(
        "(:method m-move :parameters (?x ?y - block)", "(:method m-move :parameters (?x - thing ?y - block)"
    )
    r = hddl.validate(text)
    assert r.ok and [d.code for d in r.warnings] == ["H205"], r.to_text()


def test_either_types() -> None:
    text = GOOD.replace("(:types block)", "(:types block ball)").replace(
        "(:action stack :parameters (?x ?y - block)", "(:action stack :parameters (?x - (either block ball) ?y - block)"
    )
    assert hddl.validate(text).ok


def test_decomposition_graph() -> None:
    g = decomposition_graph(hddl.parse_domain(GOOD))
    assert set(g.edges) == {(("task", "move"), ("method", "m-move")), (("method", "m-move"), ("action", "stack"))}


def test_fixture_sources_are_filled_for_snippets() -> None:
    r = hddl.validate(FIXTURES / "h201-predicate-arity.hddl")
    assert "|" in r.to_text() and "^" in r.to_text()


def test_big_init_is_checked() -> None:
    objs = " ".join(f"o{i}" for i in range(3000))
    init = " ".join(f"(clear o{i})" for i in range(3000)) + " (clear nobody) (clearr o1) (on o1)"
    prob = f"(define (problem p) (:domain d) (:objects {objs} - block) (:htn :ordered-subtasks (and (move o1 o2))) (:init {init}))"
    r = hddl.validate(GOOD, prob)
    assert sorted(d.code for d in r.errors) == ["H114", "H118", "H201"]
