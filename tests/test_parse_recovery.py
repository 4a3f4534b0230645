"""One syntax mistake inside a declaration gives one diagnostic (issue 12 §8): the declaration is
kept — name, parameters and what can be read — so no false "not declared" (H115, H116) or
"unused" (H601, H602) findings follow the real one.  Each case asserts the exact diagnostics of
``hddl.validate`` on the whole domain, and the declaration recovered."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hddl
from conftest import require_transcripts
from hddl import ast as A
from hddl.parsing import load

DOMAIN = """\
(define (domain minitransport)
  (:requirements :typing :hierarchy :negative-preconditions :method-preconditions)
  (:types location locatable - object truck package - locatable)
  (:predicates
    (at ?x - locatable ?l - location)
    (in ?p - package ?t - truck)
    (road ?from - location ?to - location))

  (:task deliver :parameters (?p - package ?l - location))
  (:task get-to :parameters (?t - truck ?l - location))

  (:method m-deliver
    :parameters (?p - package ?from - location ?to - location ?t - truck)
    :task (deliver ?p ?to)
    :subtasks (and
      (t1 (get-to ?t ?from))
      (t2 (pick-up ?t ?p ?from))
      (t3 (get-to ?t ?to))
      (t4 (drop ?t ?p ?to)))
    :ordering (and (< t1 t2) (< t2 t3) (< t3 t4)))

  (:method m-drive
    :parameters (?t - truck ?from - location ?to - location)
    :task (get-to ?t ?to)
    :precondition (and (at ?t ?from) (road ?from ?to))
    :ordered-subtasks (and
      (t1 (drive ?t ?from ?to))))

  (:method m-already-there
    :parameters (?t - truck ?l - location)
    :task (get-to ?t ?l)
    :precondition (at ?t ?l)
    :ordered-subtasks (and))

  (:action drive
    :parameters (?t - truck ?from - location ?to - location)
    :precondition (and (at ?t ?from) (road ?from ?to))
    :effect (and (not (at ?t ?from)) (at ?t ?to)))

  (:action pick-up
    :parameters (?t - truck ?p - package ?l - location)
    :precondition (and (at ?t ?l) (at ?p ?l))
    :effect (and (not (at ?p ?l)) (in ?p ?t)))

  (:action drop
    :parameters (?t - truck ?p - package ?l - location)
    :precondition (and (at ?t ?l) (in ?p ?t))
    :effect (and (not (in ?p ?t)) (at ?p ?l)))
)
"""


def _edit(old: str, new: str) -> str:
    assert DOMAIN.count(old) == 1, old
    return DOMAIN.replace(old, new)


def _findings(text: str) -> list[tuple[str, int, int, str]]:
    """(code, line, column, message) of every error and warning of hddl.validate."""
    report = hddl.validate(text)
    return [
        (d.code, d.span.line if d.span else 0, d.span.column if d.span else 0, d.message)
        for d in report
        if d.severity is not hddl.Severity.INFO
    ]


def _decl(domain: object, name: str) -> A.Task | A.Method | A.Action:
    assert isinstance(domain, A.Domain)
    decls: list[A.Task | A.Method | A.Action] = [*domain.tasks, *domain.methods, *domain.actions]
    for d in decls:
        if d.name == name:
            return d
    raise AssertionError(f"{name} was dropped")


def _names(domain: A.Domain) -> list[str]:
    decls: list[A.Task | A.Method | A.Action] = [*domain.tasks, *domain.methods, *domain.actions]
    return [x.name for x in decls]


_clean = load(DOMAIN).node
assert isinstance(_clean, A.Domain)
CLEAN: A.Domain = _clean


def test_the_clean_domain_has_no_findings() -> None:
    assert _findings(DOMAIN) == []


# (edit, expected (code, line, column, words in the message), the declaration kept, how it
# differs from the clean one: None = not at all)
CASES = {
    "missing-paren-in-precondition": (
        ("    :precondition (and (at ?t ?l) (at ?p ?l))\n    :effect (and (not (at ?p ?l)) (in ?p ?t)))",
         "    :precondition (and (at ?t ?l) (at ?p ?l)\n    :effect (and (not (at ?p ?l)) (in ?p ?t)))"),
        [("H003", 43, 5, "missing ')' to close (and opened at line 42, column 19, before ':effect'")],
        "pick-up",
        None,
    ),
    "stray-token-in-effect": (
        ("(and (not (at ?p ?l)) (in ?p ?t)))", "(and (not (at ?p ?l)) banana (in ?p ?t)))"),
        [("H001", 43, 35, "unexpected name 'banana'")],
        "pick-up",
        None,
    ),
    "extra-argument-after-a-subtask": (
        ("(t2 (pick-up ?t ?p ?from))", "(t2 (pick-up ?t ?p ?from) ?t)"),
        [("H001", 17, 33, "unexpected variable '?t'")],
        "m-deliver",
        None,
    ),
    "missing-paren-in-subtask-list": (
        ("      (t1 (get-to ?t ?from))\n      (t2", "      (t1 (get-to ?t ?from)\n      (t2"),
        [("H003", 17, 7, "missing ')' to close (t1 opened at line 16, column 7, before '('")],
        "m-deliver",
        None,
    ),
    "subtask-wrapped-twice": (
        ("      (t1 (drive ?t ?from ?to))))", "      ((drive ?t ?from ?to))))"),
        [("H001", 27, 8, "unexpected '('")],
        "m-drive",
        "unnamed",
    ),
    "broken-ordering": (
        ("(< t2 t3) (< t3 t4)", "(< t2 t3) (t3 t4)"),
        [("H001", 20, 41, "unexpected name 't3'")],
        "m-deliver",
        "ordering",
    ),
    "method-head-keyword-left-out": (
        ("    :task (deliver ?p ?to)\n", "    (deliver ?p ?to)\n"),
        [("H001", 14, 5, "unexpected '('; expected ':task'")],
        "m-deliver",
        None,
    ),
    "task-parameters-keyword-left-out": (
        ("(:task get-to :parameters (?t", "(:task get-to (?t"),
        [("H001", 10, 17, "unexpected '('")],
        "get-to",
        None,
    ),
    "stray-word-in-a-task": (
        ("(:task get-to :parameters", "(:task get-to banana :parameters"),
        [("H001", 10, 17, "unexpected name 'banana'")],
        "get-to",
        None,
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_one_mistake_one_diagnostic(name: str) -> None:
    (old, new), expected, kept, change = CASES[name]
    text = _edit(old, new)
    got = _findings(text)
    assert [(c, ln, col) for c, ln, col, _ in got] == [(c, ln, col) for c, ln, col, _ in expected], got
    for (_, _, _, message), (_, _, _, words) in zip(got, expected, strict=True):
        assert words in message, message
    node = load(text).node
    assert isinstance(node, A.Domain)
    # every declaration is there, and all but the broken one exactly as written
    assert _names(node) == _names(CLEAN)
    for other in _names(CLEAN):
        if other != kept:
            assert _decl(node, other) == _decl(CLEAN, other), other
    recovered, clean = _decl(node, kept), _decl(CLEAN, kept)
    if change is None:
        assert recovered == clean
    elif change == "ordering":
        assert isinstance(recovered, A.Method) and isinstance(clean, A.Method)
        assert [(o.before, o.after) for o in recovered.network.ordering] == [("t1", "t2"), ("t2", "t3")]
        assert recovered.network.subtasks == clean.network.subtasks
    else:  # the subtask is kept without its (missing) id
        assert isinstance(recovered, A.Method)
        [st] = recovered.network.subtasks
        assert (st.task, st.id) == ("drive", None)


def test_spans_of_a_recovered_declaration_are_the_written_text() -> None:
    text = _edit("(at ?p ?l))\n    :effect (and (not (at ?p ?l))", "(at ?p ?l)\n    :effect (and (not (at ?p ?l))")
    node = load(text).node
    assert isinstance(node, A.Domain)
    action = _decl(node, "pick-up")
    assert isinstance(action, A.Action)
    pre = action.precondition
    assert pre is not None and pre.span is not None
    # the (and ...) the ')' was inserted into ends where its last atom ends
    assert text[pre.span.start : pre.span.end] == "(and (at ?t ?l) (at ?p ?l)"


def test_two_mistakes_in_one_declaration_give_two_diagnostics_and_keep_it() -> None:
    text = _edit("(and (not (at ?p ?l)) (in ?p ?t)))", "(and (not (at ?p ?l)) banana (in ?p ?t) apple))")
    got = _findings(text)
    # each is reported; the rest of the declaration is kept, so nothing cascades
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H001", 43, 35), ("H001", 43, 53)], got
    assert "unexpected name 'banana'" in got[0][3] and "unexpected name 'apple'" in got[1][3]
    node = load(text).node
    assert isinstance(node, A.Domain)
    assert _decl(node, "pick-up") == _decl(CLEAN, "pick-up")


def test_a_declaration_broken_beyond_repair_is_dropped_as_before() -> None:
    text = _edit("(:action drop\n", "(:action drop ) ( ) ( (\n")
    parsed = load(text)
    assert parsed.report.errors
    assert isinstance(parsed.node, A.Domain)


def test_transcript_case_syntax_missing_paren() -> None:
    case = require_transcripts() / "syntax-missing-paren"
    report = hddl.validate(case / "domain.hddl", case / "problem.hddl")
    assert [(d.code, d.span.line if d.span else 0) for d in report.errors] == [("H003", 46)]
    assert not report.warnings


_TOKENS = __import__("re").findall(r"[()]|[^\s()]+", DOMAIN)
_JUNK = ["banana", "(", ")", "?z", ":effect", "and", "(p)", "-", "<"]
#: where each declaration's form starts among the tokens
_HEADS = {
    _TOKENS[k + 2]: k
    for k in range(len(_TOKENS) - 2)
    if _TOKENS[k] == "(" and _TOKENS[k + 1] in (":task", ":action", ":method")
}


@settings(max_examples=300, deadline=None)
@given(st.integers(0, len(_TOKENS) - 1), st.sampled_from(["delete", *_JUNK]))
def test_any_one_token_mistake_is_located_and_never_crashes(at: int, what: str) -> None:
    toks = list(_TOKENS)
    if what == "delete":
        del toks[at]
    else:
        toks.insert(at, what)
    text = " ".join(toks)
    parsed = load(text)
    for d in parsed.report:
        assert d.span is not None and d.span.line >= 1 and d.span.column >= 1, d
    report = hddl.validate(text)
    assert "H999" not in report.codes(), report.to_text()
    node = parsed.node
    if parsed.report.ok or not isinstance(node, A.Domain):
        return
    # a word too many, or a keyword left out, in a body never costs the declaration (a name
    # or a parenthesis left out may: then the text no longer says what was meant)
    if what == "delete" and not _TOKENS[at].startswith(":") and _TOKENS[at] != "and":
        return
    if what in ("(", ")", "(p)"):
        return
    kept = set(_names(node))
    for name, start in _HEADS.items():
        if not (start <= at <= start + 2):
            assert name in kept, (name, parsed.report.to_text())
