"""Flaws of real PDDL problems that evaluation works around as PANDA does (an object used but
never declared), and generated-domain file names whose factors come in any order."""

from __future__ import annotations

from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from hddl.goals import GoalProblemError, build_goal_problem
from vision2htn.evaluation import (
    ProblemStatus,
    evaluate,
    evaluate_dir,
    parse_output_name,
    read_output_name,
)

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"

DOMAIN = """(define (domain kitchen)
  (:types locatable location - object pot pile - locatable)
  (:predicates (at ?x - locatable ?l - location) (full ?p - pot) (near ?p - pile ?l - location))
  (:task fill :parameters (?p - pot))
  (:method m-fill :parameters (?p - pot) :task (fill ?p) :subtasks (pour ?p))
  (:action pour :parameters (?p - pot) :precondition () :effect (full ?p)))"""


def _problem(init: str, goal: str = "(full pot2)") -> str:
    return (f"(define (problem p) (:domain kitchen) (:objects pot1 - pot l1 - location) "
            f"(:init {init}) (:goal {goal}))")


def test_undeclared_object_is_an_error_by_default() -> None:
    d = hddl.parse_domain(DOMAIN)
    with pytest.raises(GoalProblemError) as e:
        build_goal_problem(d, _problem("(at pot2 l1)"))
    assert e.value.diagnostics[0].code == "H940"


def test_undeclared_object_declared_with_the_most_general_fitting_type() -> None:
    d = hddl.parse_domain(DOMAIN)
    # (at ...) allows any locatable, (full ...) only a pot: pot is the one type fitting both
    g = build_goal_problem(d, _problem("(at pot2 l1)"), undeclared="declare")
    declared = {o.name: o.type for o in g.problem.objects}
    assert declared["pot2"] == "pot"
    [w] = [x for x in g.report.diagnostics if x.code == "H946"]
    assert w.severity is hddl.Severity.WARNING
    assert "pot2 - pot" in w.message and w.span is not None and w.span.line == 1
    res = hddl.plan(g.domain, g.problem, timeout=None, max_nodes=BUDGET)
    assert res.status is hddl.PlanStatus.SOLVED
    assert hddl.verify(g.domain, g.problem, res.plan).ok


def test_undeclared_object_in_a_nested_goal_only() -> None:
    d = hddl.parse_domain(DOMAIN)
    g = build_goal_problem(d, _problem("", "(and (or (and (full pot2)) (full pot1)))"),
                           undeclared="declare")
    assert {o.name: o.type for o in g.problem.objects}["pot2"] == "pot"


def test_uninferable_type_stays_flawed_with_the_reason() -> None:
    d = hddl.parse_domain(DOMAIN)
    # a pot (full) and a pile (near): no declared type is both
    with pytest.raises(GoalProblemError) as e:
        build_goal_problem(d, _problem("(near pot2 l1)"), undeclared="declare")
    errs = [x for x in e.value.diagnostics if x.severity is hddl.Severity.ERROR]
    assert errs and all(x.code == "H940" for x in errs)
    err = errs[0]
    assert "cannot be inferred" in err.message and "(full ...), (near ...)" in err.message
    assert "no declared type fits" in err.message
    # only (at ...): both pot and pile are below locatable, so locatable itself is the answer
    g = build_goal_problem(d, _problem("(at thing l1)", "(full pot1)"), undeclared="declare")
    assert {o.name: o.type for o in g.problem.objects}["thing"] == "locatable"


def test_evaluation_declares_and_warns_and_strict_keeps_it_flawed(tmp_path: Path) -> None:
    dom = tmp_path / "kitchen.hddl"
    dom.write_text(DOMAIN)
    probs = tmp_path / "problems" / "basic"
    probs.mkdir(parents=True)
    (probs / "p1.pddl").write_text(_problem("(at pot2 l1)"))
    ev = evaluate(dom, tmp_path / "problems", jobs=1, timeout=None, max_nodes=BUDGET)
    [r] = ev.results
    assert r.status is ProblemStatus.SOLVED, r.message
    assert len(r.problem_warnings) == 1 and "pot2 - pot" in r.problem_warnings[0]
    strict = evaluate(dom, tmp_path / "problems", jobs=1, timeout=None, max_nodes=BUDGET, strict_problems=True)
    [s] = strict.results
    assert s.status is ProblemStatus.FLAWED_PROBLEM and s.problem_warnings == []


@pytest.mark.corpus
def test_study_problems_with_pot2_are_evaluated() -> None:
    """The four study problems that use pot2 without declaring it get it as a pot."""
    from conftest import require_corpora

    v = require_corpora() / "vision2htn"
    oc = v / "planning_files" / "overcooked"
    d = hddl.parse_domain(v / "outputs-sample" / "overcooked_basic_openai_withTask_withExample.hddl")
    implicit = {}
    for f in sorted((oc / "pddl_problems").glob("*/*.pddl")):
        g = build_goal_problem(d, f, roots="all", undeclared="declare")
        for w in g.report.diagnostics:
            if w.code == "H946":
                implicit[f.stem] = w.message
    assert sorted(implicit) == [
        "prob_onion_3loc_2connect_2pot_forced_collab",
        "prob_onion_tomato_3loc_2connect_2pot_3recipes",
        "prob_onion_tomato_3loc_3agents_3recipes",
        "prob_onion_tomato_5loc_2connect_2pot_3recipes"]
    assert all("'pot2 - pot'" in m for m in implicit.values())


@pytest.mark.parametrize("name", [
    "blocksworld_hard_openai_noTask_noExample.hddl",
    "blocksworld_hard_openai_noExample_noTask.hddl",
    "blocksworld_hard_noExample_openai_noTask.hddl",
])
def test_factor_words_in_any_order(name: str) -> None:
    assert parse_output_name(name) == ("blocksworld", {"tasks": "noTask", "visual": "hard",
                                                       "model": "openai",
                                                       "example": "noExample"})


def test_the_study_names_with_example_before_task() -> None:
    assert read_output_name("overcooked_intermediate_gemini_withExample_withTask.hddl") == (
        "overcooked", {"tasks": "withTask", "visual": "intermediate", "model": "gemini",
                       "example": "withExample"})


def test_known_domains_decide_where_the_domain_ends() -> None:
    # without a hint the domain stops at the first factor word; with one, a domain may hold
    # words that would otherwise be read as the model
    assert read_output_name("my_kitchen_basic_gpt_withTask_noExample.hddl")[0] == "my_kitchen"
    assert read_output_name("my_kitchen_gpt_basic_withTask_noExample.hddl",
                            ["my_kitchen"]) == ("my_kitchen", {
                                "tasks": "withTask", "visual": "basic", "model": "gpt",
                                "example": "noExample"})


@pytest.mark.parametrize(("name", "why"), [
    ("bw_basic_claude_noTask.hddl", "no withExample/noExample word"),
    ("bw_basic_claude_noTask_withTask_noExample.hddl", "two withTask/noTask words"),
    ("bw_claude_noTask_noExample.hddl", "no visual level word"),
    ("bw_null_noTask_noExample.hddl", "no model name"),
    ("bw_null_gpt_noTask_x_noExample.hddl", "the model's name is split"),
    ("null_gpt_noTask_noExample.hddl", "no domain name"),
    ("bw__null_gpt_noTask_noExample.hddl", "an empty word"),
])
def test_unrecognised_names_say_why(name: str, why: str) -> None:
    got = read_output_name(name)
    assert isinstance(got, str) and got.startswith(why), got
    assert parse_output_name(name) is None


def test_evaluate_dir_reports_unrecognised_names(tmp_path: Path) -> None:
    folder = tmp_path / "outputs"
    folder.mkdir()
    (folder / "blocksworld_basic_mine_withExample_withTask.hddl").write_text(
        (BW / "domain.hddl").read_text())
    (folder / "blocksworld_basic_mine.hddl").write_text((BW / "domain.hddl").read_text())
    probs = tmp_path / "problems" / "basic"
    probs.mkdir(parents=True)
    (probs / "reverse-three.pddl").write_text((BW / "problems/basic/reverse-three.pddl").read_text())
    res = evaluate_dir(folder, {"blocksworld": tmp_path / "problems"},
                       tasks={"blocksworld": BW / "tasks.pddl"}, jobs=1, timeout=None, max_nodes=BUDGET,
                       out=tmp_path / "out")
    assert [Path(e.file).name for e in res.entries] == [
        "blocksworld_basic_mine_withExample_withTask.hddl"]
    assert res.entries[0].factors["tasks"] == "withTask"
    why = res.skipped["blocksworld_basic_mine.hddl"]
    assert "no withTask/noTask word" in why and "any order" in why
    from vision2htn.report import write_report

    md = write_report(tmp_path / "out").markdown.read_text()
    assert "blocksworld_basic_mine.hddl" in md and "Skipped files" in md
