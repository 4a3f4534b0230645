"""Each stage of the learning loop on its own: extraction, merging, validation, external tools,
semantic checks, the repair quotes, the grouped options and their command-line flags."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from vision2htn.learning import AttemptStatus, LearnOptions, check_reply
from vision2htn.learning.external import check_backends, unknown_backends
from vision2htn.learning.extraction import ExtractStatus, extract
from vision2htn.learning.options import add_arguments, from_args
from vision2htn.learning.repair import bound_problems, quote_domain, quote_reply
from vision2htn.learning.semantic import (
    SemanticContext,
    check,
    find_trace,
    load_demo_trace,
    unused_actions,
)
from vision2htn.learning.validation import validate

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
OC = ROOT / "examples" / "overcooked"
PDDL = hddl.parse_domain((BW / "domain.pddl").read_text())
GOOD = (BW / "domain.hddl").read_text()


# --- extraction -----------------------------------------------------------------------------


def test_extract_statuses() -> None:
    assert extract("nothing here", domain_name="d").status is ExtractStatus.NO_HDDL
    e = extract("```\n" + GOOD + "\n```", domain_name="blocksworld")
    assert e.status is ExtractStatus.PARSED and e.domain is not None and e.domain.name == "blocksworld"
    bad = extract("(define (domain d) (:task t :parameters (?x)", domain_name="d")
    assert bad.status is ExtractStatus.SYNTAX_ERRORS and not bad.report.ok
    assert bad.text.startswith("(define")  # the reply's own text: its line numbers
    wrapped = extract("(:task t)", domain_name="blocksworld")
    assert wrapped.text.startswith("(define (domain blocksworld)")


# --- validation and external tools --------------------------------------------------------


def test_validate_reports_on_the_printed_text() -> None:
    broken = hddl.parse_domain(GOOD.replace("(:task grab :parameters (?x - block))", ""))
    v = validate(broken, against=PDDL)
    assert not v.report.ok
    line = next(d.span.line for d in v.report.errors if d.span is not None)
    assert "grab" in v.text.splitlines()[line - 1]  # the span points into the printed text


def test_external_stage() -> None:
    assert unknown_backends(["native", "panda", "fast-downward"]) == ["fast-downward"]
    assert check_backends(GOOD, ["native"]).diagnostics == []


def test_check_reply_times_each_stage() -> None:
    c = check_reply(GOOD, PDDL)
    assert c.status is AttemptStatus.VALID and c.merged is not None
    assert set(c.stages) == {"extract", "merge", "validate", "external"}
    assert all(t >= 0 for t in c.stages.values())
    no = check_reply("no domain", PDDL)
    assert no.status is AttemptStatus.NO_HDDL and set(no.stages) == {"extract"}


# --- repair quotes --------------------------------------------------------------------------


def test_quote_reply_and_problems_are_bounded() -> None:
    reply = "start " + "x" * 100_000 + " end"
    q = quote_reply(reply, limit=3000)
    assert q.startswith("start ") and q.endswith(" end") and len(q) < 3200
    problems = "\n".join(f"- error H115: line {i}: bad" for i in range(5000))
    b = bound_problems(problems, limit=2000)
    assert len(b) < 2200 and "further problem(s) omitted" in b


def test_quote_domain_whole_or_excerpts() -> None:
    text, whole = quote_domain(GOOD, [])
    assert whole and text == GOOD
    big = GOOD + "\n".join(f"; filler {i}" for i in range(10_000))
    diag = hddl.codes.make("H115", "x", hddl.Span("domain.hddl", 5, 1, 5, 2))
    text, whole = quote_domain(big, [diag], limit=5000)
    assert not whole and len(text) < 5200 and "     5  " in text


# --- semantic stage -------------------------------------------------------------------------


def test_unused_actions_and_problem_checks() -> None:
    d = hddl.parse_domain((OC / "domain.hddl").read_text())
    assert unused_actions(d) == []
    tasks = hddl.parse_tasks((OC / "tasks.pddl").read_text())
    probs = tuple((p.stem, hddl.parse_problem(p.read_text())) for p in sorted((OC / "problems" / "basic").glob("*.pddl"))[:2])
    rep = check(d, SemanticContext(problems=probs, tasks=tasks, max_nodes=BUDGET))
    assert rep.consistent and [o.verdict for o in rep.outcomes] == ["passed", "passed"]
    assert all(o.distance == 0 for o in rep.outcomes) and rep.report.diagnostics == []


def test_node_budget_decides_without_a_clock() -> None:
    """With ``max_nodes`` no check has a deadline: a spent time budget changes nothing, and a
    check that runs out of nodes is undecided, said in nodes (the same on every machine)."""
    d = hddl.parse_domain((OC / "domain.hddl").read_text())
    tasks = hddl.parse_tasks((OC / "tasks.pddl").read_text())
    probs = tuple((p.stem, hddl.parse_problem(p.read_text())) for p in sorted((OC / "problems" / "basic").glob("*.pddl"))[:1])
    trace = load_demo_trace(BW / "demos" / "basic" / "reverse-three" / "trace.json", PDDL)
    bw = hddl.parse_domain(GOOD)
    # budget=0: every check would get only MIN_CHECK_SECONDS; with a node budget none has a deadline
    assert check(d, SemanticContext(problems=probs, tasks=tasks, budget=0.0, max_nodes=BUDGET)).consistent
    assert check(bw, SemanticContext(traces=(trace,), budget=0.0, max_nodes=BUDGET)).consistent
    rep = check(d, SemanticContext(problems=probs, tasks=tasks, max_nodes=2))
    name = probs[0][0]
    assert [o.verdict for o in rep.outcomes] == ["undecided"] and rep.undecided == 1 and not rep.consistent
    assert rep.outcomes[0].line == f"problem {name}: no plan within 2 nodes"
    assert [x.code for x in rep.report.diagnostics] == ["H972"]
    assert "no plan found within 2 nodes" in rep.report.diagnostics[0].message
    rep = check(bw, SemanticContext(traces=(trace,), max_nodes=2))
    assert rep.undecided == 1 and rep.failed == 0
    assert rep.outcomes[0].line == "trace reverse-three: undecided (no explanation within 2 nodes)"
    assert "node budget of 2 expansions" in rep.report.diagnostics[0].message


def test_problem_that_cannot_be_posed_is_a_finding() -> None:
    # a domain whose only task cannot reach the goal predicate's task mapping: no root task
    d = hddl.parse_domain("(define (domain blocksworld) (:requirements :typing) (:types block) "
                          "(:predicates (clear ?x - block)) (:action noop :parameters (?x - block)))")
    p = hddl.parse_problem((BW / "problems" / "basic" / "move-top-block.pddl").read_text())
    rep = check(d, SemanticContext(problems=(("move-top-block", p),), max_nodes=BUDGET))
    assert not rep.consistent
    assert rep.report.diagnostics[0].code == "H971" and "no goal problem" in rep.report.diagnostics[0].message


def test_trace_is_found_and_read(tmp_path: Path) -> None:
    demo = BW / "demos" / "basic" / "reverse-three"
    assert find_trace(demo) == demo / "trace.json" == find_trace(demo / "demo.mp4")
    assert find_trace(tmp_path) is None
    t = load_demo_trace(demo / "trace.json", PDDL)
    assert t.name == "reverse-three" and t.actions[0] == ("unstack", ("C", "B"))
    assert {o.name for o in t.problem.objects} == {"A", "B", "C"}
    bad = tmp_path / "trace.json"
    bad.write_text(json.dumps({"format": "nope"}))
    with pytest.raises(ValueError):
        load_demo_trace(bad, PDDL)


# --- options --------------------------------------------------------------------------------


def test_every_option_has_one_flat_name_and_a_description() -> None:
    names = LearnOptions.flat_names()
    assert len(names) == len(list(LearnOptions.fields()))
    for _group, name, info in LearnOptions.fields():
        assert info.description, name
    o = LearnOptions.from_flat({"max_repairs": 1, "cache_mode": "replay-only", "backends": ["panda"]})
    assert o.repair.max_repairs == 1 and o.cache.cache_mode.value == "replay"
    assert o.validation.backends == ("native", "panda")
    # options over a base keep the base's other values
    o2 = LearnOptions.from_flat({"fps": 2.0}, base=o)
    assert o2.repair.max_repairs == 1 and o2.frames.fps == 2.0
    with pytest.raises(ValueError, match="did you mean max_repairs"):
        LearnOptions.from_flat({"max_repair": 1})
    with pytest.raises(ValueError, match="max_repairs"):
        LearnOptions.from_flat({"max_repairs": -1})
    flat = o.flat()
    assert flat["cache_mode"] == "replay" and flat["backends"] == ["native", "panda"]
    json.dumps(flat)  # JSON-friendly for run.json


def test_command_line_flags_come_from_the_options() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--max-repairs", "2", "--no-semantic", "--backend", "panda",
                              "--timeout", "30", "--cache-mode", "off", "--semantic-budget", "5"])
    o = from_args(args)
    assert o.repair.max_repairs == 2 and o.semantic.semantic is False
    assert o.validation.backends == ("native", "panda") and o.model.timeout == 30
    assert o.cache.cache_mode.value == "off" and o.semantic.semantic_budget == 5
    assert o.semantic.semantic_max_nodes is None
    assert from_args(parser.parse_args(["--semantic-max-nodes", "5000"])).semantic.semantic_max_nodes == 5000
    with pytest.raises(ValueError, match="semantic_max_nodes"):
        from_args(parser.parse_args(["--semantic-max-nodes", "0"]))
    # what is not given keeps the one default
    assert from_args(parser.parse_args([])) == LearnOptions()
    flags = {a for action in parser._actions for a in action.option_strings}
    for _group, name, _info in LearnOptions.fields():
        if name != "retry":
            assert any(name.replace("_", "-") in f or f in ("--backend", "--timeout") for f in flags), name


def _without_method(source: str, name: str) -> str:
    i = source.index(f"(:method {name}")
    depth = 0
    for j in range(i, len(source)):
        depth += {"(": 1, ")": -1}.get(source[j], 0)
        if depth == 0:
            return source[:i] + source[j + 1:]
    raise AssertionError(name)


def test_traces_explained_or_not() -> None:
    trace = load_demo_trace(BW / "demos" / "basic" / "reverse-three" / "trace.json", PDDL)
    good = hddl.parse_domain(GOOD)
    rep = check(good, SemanticContext(traces=(trace,), max_nodes=BUDGET))
    assert rep.consistent and rep.outcomes[0].line == "trace reverse-three: explained (6 steps)"
    # without grabbing a block from another one, B can be unstacked only to clear A (and must
    # then be put down): the demonstration's (stack B C) right after (unstack B A) is unexplained
    lacking = hddl.parse_domain(_without_method(GOOD, "m-grab-from-block"))
    rep = check(lacking, SemanticContext(traces=(trace,), max_nodes=BUDGET))
    assert not rep.consistent
    d = rep.report.diagnostics[0]
    assert d.code == "H970" and "explains only the first 3 of 6" in d.message
    assert "step 4, `(stack B C)`, is not explained" in d.message
    assert "expected (putdown B)" in d.message and d.hint is not None
