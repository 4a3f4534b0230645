"""Deep nesting (issue 12): the parser enforces one nesting limit with a located error, and
every public function and command works on everything below it without touching the
interpreter's recursion limit."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from hddl.cli import main
from hddl.parsing.core import MAX_NESTING

#: formula levels that fill the limit exactly: (:action  :precondition <levels> (p ?x))
AT_LIMIT = MAX_NESTING - 2
SHAPES = ("and", "not", "mix")
_MIX = ("(and ", "(or ", "(imply (q) ", "(exists (?y) ", "(forall (?z) ")


def nest(levels: int, shape: str, inner: str = "(p ?x)") -> str:
    if shape == "mix":
        head = "".join(_MIX[i % len(_MIX)] for i in range(levels))
    else:
        head = f"({shape} " * levels
    return head + inner + ")" * levels


def domain_text(pre: str, eff: str = "(and (not (p ?x)))") -> str:
    return f"""(define (domain d)
 (:requirements :typing :hierarchy :negative-preconditions :universal-preconditions
  :existential-preconditions :disjunctive-preconditions :conditional-effects)
 (:predicates (p ?x) (q))
 (:task t :parameters (?x))
 (:method m :parameters (?x) :task (t ?x) :precondition {pre} :ordered-subtasks (a ?x))
 (:action a :parameters (?x)
  :precondition {pre}
  :effect {eff}))
"""


PROBLEM = "(define (problem pr) (:domain d) (:objects o) (:htn :ordered-subtasks (t o)) (:init (p o) (q)))"
# "not" nested an even number of times keeps (p ?x) true, so the problem stays solvable
DEEP_EFFECT = nest(AT_LIMIT - 3, "and", "(forall (?w) (when (q) (not (p ?x))))")


@pytest.fixture(autouse=True)
def _recursion_limit_untouched() -> None:
    before = sys.getrecursionlimit()
    yield
    assert sys.getrecursionlimit() == before


@pytest.mark.parametrize("shape", SHAPES)
def test_everything_works_at_the_limit(shape: str) -> None:
    levels = AT_LIMIT if shape != "not" else AT_LIMIT - AT_LIMIT % 2
    text = domain_text(nest(levels, shape), DEEP_EFFECT)
    d = hddl.parse_domain(text)
    again = hddl.parse_domain(hddl.dumps(d))
    assert again == d and hash(again) == hash(d)
    assert repr(d.actions[0].precondition).count("(") >= levels
    assert json.loads(hddl.to_json(d))["actions"][0]["name"] == "a"
    p = hddl.parse_problem(PROBLEM)
    assert hddl.validate(d, p).ok
    result = hddl.plan(d, p, timeout=None, max_nodes=BUDGET)
    assert result.status is hddl.PlanStatus.SOLVED, result.message
    assert result.plan is not None and hddl.verify(d, p, result.plan).ok
    from hddl.planner.grounding import ground

    assert ground(d, p).actions


def test_goal_problem_at_the_limit() -> None:
    d = hddl.parse_domain(domain_text("(p ?x)"))
    goal = nest(MAX_NESTING - 2, "and", "(q)")
    pddl = f"(define (problem g) (:domain d) (:objects o) (:init (p o) (q)) (:goal {goal}))"
    p = hddl.goal_problem(d, pddl, roots="all")
    assert p.goal is not None and hddl.parse_problem(hddl.dumps(p)) == p


@pytest.mark.parametrize("levels", [5_000, 100_000])
def test_deeper_is_one_located_error(levels: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = domain_text(nest(levels, "and"))
    loaded = hddl.load(text, filename="deep.hddl")
    deep = [x for x in loaded.report.diagnostics if x.code == "H049"]
    assert len(deep) == 2  # the method and the action, each once
    assert all(x.span is not None and x.span.line in (6, 8) for x in deep)
    # the first "(" past the limit: MAX_NESTING - 1 "(and " after ":precondition "
    action_line = text.splitlines()[8 - 1]
    assert deep[1].span is not None
    assert deep[1].span.column == action_line.index("(and ") + 1 + 5 * (MAX_NESTING - 1)
    with pytest.raises(hddl.ParseError) as info:
        hddl.parse_domain(text)
    assert "H049" in str(info.value) or any(x.code == "H049" for x in info.value.diagnostics)
    report = hddl.validate(text)
    assert not report.ok and "H049" in {x.code for x in report.errors}
    assert hddl.plan(text, PROBLEM).status is hddl.PlanStatus.ERROR
    verdict = hddl.verify(text, PROBLEM, "==>\n1 a o\nroot 0\n0 t o -> m 1\n<==\n")
    assert not verdict.ok and "H049" in verdict.codes()
    pddl = f"(define (problem g) (:domain d) (:objects o) (:init (p o)) (:goal {nest(levels, 'and', '(q)')}))"
    with pytest.raises((hddl.ParseError, hddl.GoalProblemError)):
        hddl.goal_problem(hddl.parse_domain(domain_text("(p ?x)")), pddl)
    # every command: a located message, exit status 1 or 2, never a traceback
    f = tmp_path / "deep.hddl"
    f.write_text(text)
    pf = tmp_path / "p.hddl"
    pf.write_text(PROBLEM)
    plan = tmp_path / "plan.txt"
    plan.write_text("==>\n1 a o\nroot 0\n0 t o -> m 1\n<==\n")
    for argv, status in (
        (["check", str(f)], 1),
        (["fmt", str(f)], 2),
        (["parse", "--json", str(f)], 2),
        (["plan", str(f), str(pf)], 2),
        (["check", str(f), str(pf), "--plan", str(plan)], 1),
    ):
        assert main(argv) == status, argv
        out, err = capsys.readouterr()
        assert f"{f}:6:" in out + err and "H049" in out + err, argv
        assert "Traceback" not in out + err


@pytest.mark.parametrize("levels", [600, 5_000, 100_000])
def test_a_deep_model_reply_goes_back_to_the_model(levels: int, tmp_path: Path) -> None:
    """``vision2htn learn`` on a reply nested deep: one located error back to the model, whose
    next reply is learned (600 crashed it in ``hddl.dumps``)."""
    from fake_llm_server import FakeLLMServer, text

    from vision2htn.learning import LearnStatus, learn
    from vision2htn.transport import Transport

    bw = Path(__file__).resolve().parent.parent / "examples" / "blocksworld"
    good = (bw / "domain.hddl").read_text()
    i = good.index(":precondition (") + len(":precondition ")
    deep = good[:i] + "(and " * levels + good[i:].replace(")", ")" + ")" * levels, 1)
    with FakeLLMServer() as srv:
        srv.push(text(deep), text(good))
        env = {"OPENAI_API_KEY": "sk-test"}
        t = Transport(cache=tmp_path / "c.sqlite", env=env, base_urls={"openai": srv.base_url("openai")},
                      sleep=lambda s: None)
        try:
            r = learn(None, bw / "domain.pddl", model="openai:gpt-4o", transport=t)
        finally:
            t.close()
        assert [a.status.value for a in r.attempts] == ["invalid", "valid"]
        assert r.status is LearnStatus.VALID
        assert "H049" in srv.requests[1].text or "nested more than" in srv.requests[1].text


def test_problem_forms_are_limited_too() -> None:
    goal = nest(5_000, "or", "(q)")
    loaded = hddl.load(f"(define (problem g) (:domain d) (:objects o) (:init) (:goal {goal}))")
    assert [x.code for x in loaded.report.errors] == ["H049"]


def test_every_command_works_at_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The commands on a file nested exactly as deep as the parser reads: ``hddl fmt``,
    ``hddl parse --json``, ``hddl check`` (with a plan) and ``hddl plan`` (fmt and parse --json
    raised RecursionError from 500 levels before the limit existed)."""
    f, pf, out = tmp_path / "d.hddl", tmp_path / "p.hddl", tmp_path / "plan.txt"
    f.write_text(domain_text(nest(AT_LIMIT, "mix"), DEEP_EFFECT))
    pf.write_text(PROBLEM)
    assert main(["fmt", str(f)]) == 0
    formatted = capsys.readouterr().out
    assert hddl.parse_domain(formatted) == hddl.parse_domain(f)
    assert main(["parse", "--json", str(f)]) == 0
    assert json.loads(capsys.readouterr().out)["actions"][0]["name"] == "a"
    assert main(["plan", str(f), str(pf), "--timeout", "0", "--max-nodes", str(BUDGET), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["check", str(f), str(pf), "--plan", str(out)]) == 0
    assert "plan valid: " in capsys.readouterr().out
