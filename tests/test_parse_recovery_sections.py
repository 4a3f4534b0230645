"""One syntax mistake in any section of a domain or problem gives one diagnostic (issue 12 §8).

``(:requirements ...)``, ``(:types ...)``, ``(:predicates ...)``, ``(:objects ...)``,
``(:init ...)``, ``(:htn ...)``, ``(:goal ...)`` and the other top-level forms are repaired as
declarations are (:mod:`hddl.parsing.recovery`): the section is kept with every element that
can be read, so a broken ``:predicates`` entry does not make every use of the other predicates
"undeclared" (H114), nor a broken ``:objects`` list every object "not an object" (H118).

Each case gives the whole-file findings of ``hddl.validate`` (exactly one) and the section as
recovered.  The cascade each case gave before sections were repaired (the section dropped) is
in the comment: that count is what the test would see without the repair.
"""

from __future__ import annotations

from typing import Any

import pytest
from test_parse_recovery import DOMAIN

import hddl
from hddl import ast as A
from hddl.parsing import load

PROBLEM = """\
(define (problem p1) (:domain minitransport)
  (:requirements :typing)
  (:objects l1 l2 - location t1 - truck p1 - package)
  (:htn :parameters () :subtasks (and (task0 (deliver p1 l2))) :ordering ())
  (:init (at t1 l1) (at p1 l1) (road l1 l2) (road l2 l1))
  (:goal (and (at p1 l2))))
"""

NUMERIC = """\
(define (domain fuel)
  (:requirements :typing :hierarchy :numeric-fluents)
  (:types car)
  (:predicates (moved ?c - car))
  (:functions (fuel ?c - car) (capacity ?c - car) - number)
  (:task move :parameters (?c - car))
  (:method m-move :parameters (?c - car) :task (move ?c) :ordered-subtasks (and (drive ?c)))
  (:action drive :parameters (?c - car)
    :precondition (>= (fuel ?c) 1)
    :effect (and (moved ?c) (decrease (fuel ?c) 1) (assign (capacity ?c) 10))))
"""


#: the domain with a constant, used in a method's precondition
CONSTANTS = DOMAIN.replace("(:predicates", "(:constants home - location)\n  (:predicates", 1).replace(
    ":precondition (at ?t ?l)\n", ":precondition (and (at ?t ?l) (not (at ?t home)))\n", 1)
#: the problem with state constraints
CONSTRAINED = PROBLEM.replace("(:goal (and (at p1 l2))))", "(:goal (and (at p1 l2)))\n  (:constraints (and (road l1 l2) (road l2 l1))))")


def _findings(domain: str, problem: str | None = None) -> list[tuple[str, int, int, str]]:
    report = hddl.validate(domain, problem)
    return [
        (d.code, d.span.line if d.span else 0, d.span.column if d.span else 0, d.message)
        for d in report
        if d.severity is not hddl.Severity.INFO
    ]


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _section(node: Any, field: str) -> Any:
    return getattr(node, field)


_CLEAN_DOMAIN = load(DOMAIN).node
_CLEAN_PROBLEM = load(PROBLEM).node
_CLEAN_NUMERIC = load(NUMERIC).node
_CLEAN_CONSTANTS = load(CONSTANTS).node
_CLEAN_CONSTRAINED = load(CONSTRAINED).node

# name: (which file, old, new, expected (code, line, column, words), the field kept, how:
# "same" = equal to the clean file's; a callable = a check of the recovered value)
CASES: dict[str, tuple[str, str, str, tuple[str, int, int, str], str, Any]] = {
    # before: 4 (the requirements dropped: three H502 "requirement not declared")
    "requirements-flag-without-colon": (
        "domain", "(:requirements :typing", "(:requirements typing :typing",
        ("H001", 2, 18, "unexpected name 'typing'"), "requirements", "same",
    ),
    # before: 29 (the types dropped: every typed parameter "type not declared", H113)
    "types-name-in-parentheses": (
        "domain", "(:types location locatable - object", "(:types location (locatable) - object",
        ("H001", 3, 20, "unexpected '('"), "types", "same",
    ),
    # before: 29
    "types-dash-twice": (
        "domain", "(:types location locatable - object", "(:types location locatable - - object",
        ("H001", 3, 32, "unexpected '-'"), "types", "same",
    ),
    # before: 11 (the predicates dropped: every atom "predicate not declared", H114)
    "predicates-missing-paren": (
        "domain", "(in ?p - package ?t - truck)", "(in ?p - package ?t - truck",
        ("H003", 7, 5, "missing ')' to close (in opened at line 6, column 5, before '('"),
        "predicates", "same",
    ),
    # before: 10
    "predicates-stray-word": (
        "domain", "(in ?p - package ?t - truck)", "(in ?p - package banana ?t - truck)",
        ("H001", 6, 22, "unexpected name 'banana'"), "predicates", "same",
    ),
    # before: 9 (the objects dropped: every use "not an object or constant", H118)
    "objects-name-in-parentheses": (
        "problem", "l2 - location t1 - truck", "l2 - location (t1) - truck",
        ("H001", 3, 30, "unexpected '('"), "objects", "same",
    ),
    # before: 9; the message names what fits there (an object, not a type)
    "objects-variable-for-a-name": (
        "problem", "l2 - location t1 - truck", "l2 - location ?t1 - truck",
        ("H001", 3, 30, "unexpected variable '?t1'; expected ')' or an object name"),
        "objects", "same",
    ),
    # before: 2 (the H003 of the form beside the parser's error) and the facts lost
    "init-missing-paren": (
        "problem", "(at p1 l1) (road l1 l2)", "(at p1 l1 (road l1 l2)",
        ("H003", 5, 31, "missing ')' to close (at opened at line 5, column 21, before '('"),
        "init", "same",
    ),
    # before: 1, and the facts lost
    "init-stray-variable": (
        "problem", "(at p1 l1) (road l1 l2)", "(at p1 l1) ?x (road l1 l2)",
        ("H001", 5, 32, "unexpected variable '?x'"), "init", "same",
    ),
    # before: 1, and the goal lost
    "goal-stray-word": (
        "problem", "(:goal (and (at p1 l2)))", "(:goal (and (at p1 l2) banana))",
        ("H001", 6, 26, "unexpected name 'banana'"), "goal", "same",
    ),
    # before: 1, and the initial task network lost (the problem had nothing to solve)
    "htn-stray-word": (
        "problem", "(task0 (deliver p1 l2))", "(task0 (deliver p1 l2) banana)",
        ("H001", 4, 62, "unexpected name 'banana'"), "htn", "same",
    ),
    # before: 1, and the initial task network lost
    "htn-ordering-without-operator": (
        "problem", ":ordering ()", ":ordering (t1 t2)",
        ("H001", 4, 75, "unexpected name 't1'"), "htn",
        lambda h: h.network.subtasks == _CLEAN_PROBLEM.htn.network.subtasks  # type: ignore[union-attr]
        and h.network.ordering == (),
    ),
    # before: 2 (the constants dropped: the use of 'home' "not an object or constant", H118)
    "constants-variable-for-a-name": (
        "constants", "(:constants home - location)", "(:constants ?home - location)",
        ("H001", 4, 15, "unexpected variable '?home'; expected ')' or a constant name"),
        "constants", "same",
    ),
    # before: 2; the type in parentheses is read as (either location)
    "constants-type-in-parentheses": (
        "constants", "(:constants home - location)", "(:constants home - (location))",
        ("H001", 4, 23, "unexpected name 'location'; expected 'either'"), "constants",
        lambda c: [(x.name, str(x.type)) for x in c] == [("home", "(either location)")],
    ),
    # before: 3 (the problem's domain dropped: "problem has no (:domain NAME)" and more)
    "domain-stray-word": (
        "problem", "(:domain minitransport)", "(:domain minitransport extra)",
        ("H001", 1, 45, "unexpected name 'extra'"), "domain", "same",
    ),
    # before: 1, and the constraints lost
    "problem-constraints-stray-variable": (
        "constrained", "(road l1 l2) (road l2 l1))))", "(road l1 l2) ?x (road l2 l1))))",
        ("H001", 7, 35, "unexpected variable '?x'"), "constraints", "same",
    ),
    # before: 3 (the functions dropped: each use "function not declared", H120)
    "functions-stray-word": (
        "numeric", "(capacity ?c - car) - number", "(capacity ?c - car) banana - number",
        ("H001", 5, 51, "unexpected name 'banana'"), "functions", "same",
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_one_mistake_in_a_section_is_one_finding(name: str) -> None:
    which, old, new, expected, field, how = CASES[name]
    base = {"domain": DOMAIN, "problem": PROBLEM, "numeric": NUMERIC, "constants": CONSTANTS,
            "constrained": CONSTRAINED}[which]
    clean = {"domain": _CLEAN_DOMAIN, "problem": _CLEAN_PROBLEM, "numeric": _CLEAN_NUMERIC,
             "constants": _CLEAN_CONSTANTS, "constrained": _CLEAN_CONSTRAINED}[which]
    text = _edit(base, old, new)
    got = _findings(DOMAIN, text) if which in ("problem", "constrained") else _findings(text)
    code, line, column, words = expected
    assert [(c, ln, col) for c, ln, col, _ in got] == [(code, line, column)], got
    assert words in got[0][3], got[0][3]
    node = load(text).node
    recovered = _section(node, field)
    if how == "same":
        assert recovered == _section(clean, field)
    else:
        assert how(recovered), recovered
    # every other part of the file is as written
    for other in ("requirements", "types", "constants", "predicates", "tasks", "methods",
                  "actions", "objects", "init", "goal", "htn", "functions", "domain", "constraints"):
        if other != field and hasattr(clean, other):
            assert _section(node, other) == _section(clean, other), other


def test_the_clean_files_have_no_findings() -> None:
    assert _findings(DOMAIN, PROBLEM) == []
    assert _findings(NUMERIC) == []
    assert _findings(CONSTANTS) == []
    assert _findings(DOMAIN, CONSTRAINED) == []


def test_a_section_broken_beyond_repair_is_dropped_with_its_error() -> None:
    text = _edit(PROBLEM, "(:goal (and (at p1 l2)))", "(:goal ) ( ) ( (at p1 l2)))")
    parsed = load(text)
    assert parsed.report.errors
    node = parsed.node
    assert isinstance(node, A.Problem) and node.objects == _CLEAN_PROBLEM.objects  # type: ignore[union-attr]


def test_an_extra_paren_closing_a_section_early_is_one_finding() -> None:
    # before: one "unexpected ... between top-level forms" per atom after it (6,279 on the
    # IPC Minecraft problem with one '(' deleted); now one H004 and every fact kept
    facts = " ".join(f"(road l{k} l{k + 1})" for k in range(2000))
    big = _edit(PROBLEM, "(road l1 l2) (road l2 l1))", f"(road l1 l2) (road l2 l1)) {facts})")
    clean = load(_edit(PROBLEM, "(road l1 l2) (road l2 l1))", f"(road l1 l2) (road l2 l1) {facts})")).node
    parsed = load(big)
    assert [(d.code, d.span.line if d.span else 0) for d in parsed.report] == [("H004", 5)], parsed.report.to_text()
    assert "extra ')': it closes (:init opened at line 5" in parsed.report.diagnostics[0].message
    assert parsed.node.init == clean.init  # type: ignore[union-attr]


def test_an_extra_paren_closing_the_predicates_early_is_one_finding() -> None:
    text = _edit(DOMAIN, "(at ?x - locatable ?l - location)", "(at ?x - locatable ?l - location))")
    got = _findings(text)
    # before: 2 ("unexpected '(' between top-level forms" for the next predicate, then every
    # use of 'in' and 'road' "not declared", H114)
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H004", 5, 38)], got
    assert load(text).node.predicates == _CLEAN_DOMAIN.predicates  # type: ignore[union-attr]


def test_a_paren_too_many_in_a_section_is_one_finding() -> None:
    # before: 2 (the parser's "unexpected '('" and "missing ')' to close (:objects") and every
    # object after it lost (H118 for each use)
    text = _edit(PROBLEM, "l2 - location t1 - truck", "l2 - location (t1 - truck")
    got = _findings(DOMAIN, text)
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H001", 3, 30)], got
    assert load(text).node.objects == _CLEAN_PROBLEM.objects  # type: ignore[union-attr]


def test_every_one_token_mistake_in_a_problem_gives_few_syntax_findings() -> None:
    """Every word or parenthesis of the problem deleted, or a stray token inserted before it:
    never more than 4 syntax findings, and 1 for most (488 of 664; before the sections were repaired: up
    to 13, one for 372 of 664)."""
    import re

    toks = re.findall(r"[()]|[^\s()]+", PROBLEM)
    counts: list[int] = []
    for at in range(len(toks)):
        for what in ("delete", "banana", "(", ")", "?z", ":effect", "and", "-"):
            edited = list(toks)
            if what == "delete":
                del edited[at]
            else:
                edited.insert(at, what)
            report = load(" ".join(edited)).report
            counts.append(sum(1 for d in report if d.code < "H100" and d.severity is not hddl.Severity.INFO))
    assert max(counts) <= 4, max(counts)
    assert counts.count(1) >= 485, counts.count(1)


def test_an_extra_paren_inside_an_action_is_one_finding() -> None:
    # before: 2 (a syntax error at the atom after it, and "extra ')': it closes (define ...)")
    text = _edit(DOMAIN, "(and (not (at ?p ?l)) (in ?p ?t)))", "(and (not (at ?p ?l))) (in ?p ?t)))")
    got = _findings(text)
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H004", 43, 34)], got
    assert "extra ')': it closes (:action pick-up opened at line 40" in got[0][3]
    assert load(text).node.actions == _CLEAN_DOMAIN.actions  # type: ignore[union-attr]


def test_an_extra_paren_after_a_form_is_one_finding_on_it() -> None:
    text = _edit(PROBLEM, "  (:goal", "  ) (:goal")
    got = _findings(DOMAIN, text)
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H004", 6, 3)], got
    assert "extra ')' after the end of (:init opened at line 5" in got[0][3]
    assert load(text).node == _CLEAN_PROBLEM
