"""Syntax errors: code, line and column of each error fixture (tests/fixtures/parse/errors),
recovery, and the ParseError contract."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hddl
from hddl.diagnostics import Severity
from hddl.parsing import load

FIX = Path(__file__).parent / "fixtures" / "parse" / "errors"

# fixture -> [(code, line, column, words the message must contain)], and whether a node is built
CASES: dict[str, tuple[list[tuple[str, int, int, str]], bool]] = {
    "unclosed_method.hddl": ([("H003", 7, 3, "missing ')' to close (:method m-drive opened at line 3")], True),
    "eof_in_action.hddl": ([("H009", 5, 1, "missing ')' to close (:action a opened at line 3")], True),
    "extra_rparen.hddl": ([("H004", 2, 23, "extra ')'")], True),
    "text_after_end.hddl": ([("H007", 4, 1, "text after the end of the domain")], True),
    "unknown_toplevel.hddl": ([("H008", 3, 4, "not a top-level form of a domain")], True),
    "problem_form_in_domain.hddl": ([("H008", 2, 4, "':objects' is not a top-level form")], True),
    "typo_precondition.hddl": ([("H006", 2, 31, "read as ':precondition'")], True),
    "typo_toplevel.hddl": ([("H006", 2, 4, "read as ':predicates'")], True),
    "unknown_keyword.hddl": ([("H005", 2, 31, "expected ')', ':effect', ':parameters' or ':precondition'")], True),
    "predicate_without_name.hddl": ([("H001", 2, 17, "expected a predicate name")], True),
    "parameters_without_parens.hddl": ([("H001", 2, 26, "unexpected variable '?x'; expected '('")], True),
    "duplicate_parameters.hddl": ([("H010", 2, 31, "duplicate :parameters in action a")], True),
    "ordering_missing_id.hddl": ([("H001", 3, 64, "expected a subtask id")], True),
    "or_in_effect.hddl": ([("H001", 2, 43, "unexpected '('")], True),
    "dangling_dash.hddl": ([("H001", 2, 15, "expected '(' or a type name")], True),
    "empty.hddl": ([("H002", 1, 1, "empty input")], False),
    "not_a_definition.hddl": ([("H012", 1, 1, "expected '(define (domain NAME)'")], False),
    "bad_head.hddl": ([("H001", 1, 10, "expected 'domain', 'problem' or 'tasks'")], False),
    "duplicate_goal.hddl": ([("H010", 4, 4, "duplicate (:goal ...)")], True),
    "unclosed_init.hddl": ([("H003", 4, 3, "missing ')' to close (:init opened at line 3")], True),
    "keyword_in_subtasks.hddl": ([("H005", 3, 71, "unexpected ':bogus'; expected '(' or ')'")], True),
    # one bad declaration does not hide the next one
    "two_bad_actions.hddl": (
        [("H001", 4, 67, "unexpected name 'extra'"), ("H001", 5, 62, "unexpected '('")],
        True,
    ),
}


def test_every_fixture_has_a_case() -> None:
    assert sorted(CASES) == sorted(p.name for p in FIX.iterdir())


@pytest.mark.parametrize("name", sorted(CASES))
def test_error_located(name: str) -> None:
    expected, builds = CASES[name]
    parsed = load(FIX / name)
    got = [(d.code, d.span.line, d.span.column) for d in parsed.report if d.span is not None]
    assert got == [(c, ln, col) for c, ln, col, _ in expected], parsed.report.to_text()
    for d, (_, _, _, words) in zip(parsed.report, expected, strict=True):
        assert words in d.message, d.message
        assert d.span is not None and d.span.file == str(FIX / name)
    assert (parsed.node is not None) == builds
    text = parsed.report.to_text()
    assert "^" in text and "Traceback" not in text  # caret snippets, never a raw exception
    assert "lark" not in text.lower() and "Token(" not in text


@pytest.mark.parametrize(
    ("name", "hint"),
    [
        ("predicate_without_name.hddl", "a predicate is declared as (name ?x - type ...)"),
        ("parameters_without_parens.hddl", "the parameters are a list in parentheses"),
        ("dangling_dash.hddl", "a '-' must be followed by one type"),
        ("typo_precondition.hddl", "did you mean ':precondition'?"),
        ("unknown_toplevel.hddl", "did you mean ':functions'?"),
        ("or_in_effect.hddl", "'or' cannot appear here"),
    ],
)
def test_hints(name: str, hint: str) -> None:
    d = load(FIX / name).report.diagnostics[0]
    assert d.hint is not None and hint in d.hint


def test_ordering_example_hint() -> None:
    text = "(define (domain d) (:method m :parameters () :task (t) :subtasks () :ordering (and (t1 t2))))"
    [d] = load(text).report.diagnostics
    assert (d.span.line, d.span.column) == (1, 85)  # type: ignore[union-attr]
    assert d.hint == "an ordering is (< id1 id2), several in (and ...)"


def test_parse_raises_with_all_diagnostics() -> None:
    with pytest.raises(hddl.ParseError) as info:
        hddl.parse_domain(FIX / "two_bad_actions.hddl")
    assert [d.code for d in info.value.diagnostics] == ["H001", "H001"]
    assert "two_bad_actions.hddl:4:67" in str(info.value)


def test_warnings_do_not_raise() -> None:
    d = hddl.parse_domain(FIX / "typo_precondition.hddl")
    assert d.actions[0].precondition is not None


def test_unclosed_method_is_recovered() -> None:
    parsed = load(FIX / "unclosed_method.hddl")
    assert isinstance(parsed.node, hddl.Domain)
    assert [m.name for m in parsed.node.methods] == ["m-drive"]
    assert [a.name for a in parsed.node.actions] == ["a"]


def test_wrong_kind() -> None:
    parsed = load("(define (problem p) (:domain d))", kind="domain")
    assert parsed.node is None and parsed.report.codes() == ["H011"]
    with pytest.raises(hddl.ParseError):
        hddl.parse_domain("(define (problem p) (:domain d))")


def test_overcooked_tasks_typo(corpora: Path) -> None:
    path = corpora / "vision2htn/planning_files/overcooked/overcooked_predefined_tasks.pddl"
    parsed = load(path)
    [d] = parsed.report.diagnostics
    assert (d.code, d.severity, d.span.line, d.span.column) == ("H006", Severity.WARNING, 44, 5)  # type: ignore[union-attr]
    assert d.hint == "did you mean ':parameters'?" and d.context == "task t-get-to"
    assert "44 |     :parameter (?a - agent ?l - location)" in parsed.report.to_text()
    tasks = hddl.parse_tasks(path)  # recovered: returned, not raised
    t = tasks.task("t-get-to")
    assert t is not None and [p.name for p in t.parameters] == ["?a", "?l"]


def test_planning_files_problems_parse(corpora: Path) -> None:
    # the basic overcooked problems whose goal parentheses look misplaced are well formed;
    # undeclared objects are the validator's business
    base = corpora / "vision2htn/planning_files/overcooked/pddl_problems/basic"
    for name in ("prob_onion_1loc_2pot_1dev.pddl", "prob_onion_2connectedLoc_2pot_1dev.pddl"):
        p = hddl.parse_problem(base / name)
        assert p.goal is not None and len(hddl.ast.conjuncts(p.goal)) == 2


def test_cli_reports_and_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hddl.cli import main

    assert main(["parse", str(FIX / "unclosed_method.hddl")]) == 2
    err = capsys.readouterr().err
    assert "unclosed_method.hddl:7:3: error[H003]" in err and "Traceback" not in err
    assert main(["parse", str(tmp_path / "missing.hddl")]) == 2
    good = tmp_path / "d.hddl"
    good.write_text("(define (domain d) (:action a))")
    assert main(["parse", str(good), "--json"]) == 0
    assert '"kind": "Domain"' in capsys.readouterr().out


_WORDS = ["(", ")", "(", ")", "define", "domain", "problem", "tasks", "d", ":predicates", ":action",
          ":method", ":task", ":parameters", ":parameter", ":precondition", ":effect", ":subtasks",
          ":ordering", ":init", ":objects", ":htn", ":goal", "and", "not", "or", "forall", "when",
          "=", "<", "-", "?x", "?y", "a", "b", "1", "2.5", ":typing", ";c\n", "\n", "either",
          "increase", "(total-cost)", ":requirements", ":types", ":causallinks", "sortof"]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(_WORDS), max_size=40), st.sampled_from(["domain", "problem", "tasks"]))
def test_load_never_raises(words: list[str], kind: str) -> None:
    text = f"(define ({kind} x) " + " ".join(words)
    parsed = load(text)
    for d in parsed.report:
        assert d.span is not None and d.span.line >= 1 and d.span.column >= 1
        assert d.code.startswith("H0")
    if parsed.report.ok and parsed.node is not None:
        assert hddl.parse(text) == parsed.node
    else:
        with pytest.raises(hddl.ParseError):
            hddl.parse(text)


def test_typo_in_a_network_keyword_is_recovered_not_a_crash() -> None:
    # found by fuzzing the validator: a recovered keyword kept its misspelt text
    text = "(define (domain d) (:task t :parameters ()) (:method m :parameters () :task (t) :ordered-subtasks: (and)))"
    parsed = hddl.load(text)
    assert parsed.node is not None
    assert parsed.node.methods[0].network.ordered
    assert any(d.span is not None and d.span.line == 1 for d in parsed.report)
