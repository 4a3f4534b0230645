"""Lexical details as PANDA's lexer reads them (issue 12 §8): one parametrized case per variant.

Each variant is a one-spot edit of a small valid domain and problem.  The verdict recorded for
pandaPIparser (``accept``: exit 0; ``reject``: a non-zero exit) was found by running the real
parser; the live test re-runs it when pandaPIparser is on PATH (CI puts
``../shared/backends/panda`` there) and fails if PANDA's verdict changes.  Ours is asserted
always:

* ``accept`` — no error and no syntax finding (H0xx) from ``hddl.validate``: what PANDA
  accepts, we accept (the rule of this test: a PANDA ``accept`` must be ours too; semantic
  warnings such as a requirement not declared are not lexical and are not counted);
* ``warn`` — read, with one H047 warning located on the word PANDA rejects (a documented choice:
  docs/grammar.md, "PANDA's lexical rules");
* ``reject`` — a located syntax error (H001 ...), as PANDA rejects it.

A PANDA ``reject`` is an ``accept`` here only where it is not a lexical matter and the docs say
why (the last variables of a parameter list left untyped, ``either`` types: PDDL reads both).
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

import hddl
from conftest import live_panda_parser

DOMAIN = """\
(define (domain minitransport)
  (:requirements :typing :hierarchy :negative-preconditions :method-preconditions :equality)
  (:types location locatable - object truck package - locatable)
  (:predicates (at ?x - locatable ?l - location) (in ?p - package ?t - truck) (road ?from - location ?to - location))
  (:task deliver :parameters (?p - package ?l - location))
  (:task get-to :parameters (?t - truck ?l - location))
  (:method m-deliver
    :parameters (?p - package ?from - location ?to - location ?t - truck)
    :task (deliver ?p ?to)
    :ordered-subtasks (and (t1 (get-to ?t ?from)) (t2 (pick-up ?t ?p ?from)) (t3 (get-to ?t ?to)) (t4 (drop ?t ?p ?to))))
  (:method m-drive
    :parameters (?t - truck ?from - location ?to - location)
    :task (get-to ?t ?to)
    :precondition (not (= ?from ?to))
    :subtasks (and (t1 (drive ?t ?from ?to)))
    :ordering ())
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
PROBLEM = """\
(define (problem deliver-two)
  (:domain minitransport)
  (:objects depot market - location truck1 - truck crate1 crate2 - package)
  (:htn :parameters () :ordered-subtasks (and (task1 (deliver crate1 market)) (task2 (deliver crate2 depot))))
  (:init (road depot market) (road market depot) (at truck1 depot) (at crate1 depot) (at crate2 market))
)
"""

Edit = Callable[[str], str]


def sub(old: str, new: str, *, every: bool = False) -> Edit:
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new) if every else text.replace(old, new, 1)

    return edit


#: name: (the file edited, the edit, PANDA's verdict, ours, the word our H047/H001 is on)
VARIANTS: dict[str, tuple[str, Edit, str, str, str | None]] = {
    # a '-' glued to a type: its own token in PANDA's lexer (the IPC 2023 case)
    "dash-glued-to-parameter-type": ("domain", sub("?l - location))\n  (:task get-to", "?l -location))\n  (:task get-to"), "accept", "accept", None),
    "dash-glued-to-supertype": ("domain", sub("locatable - object", "locatable -object"), "accept", "accept", None),
    "dash-glued-to-object-type": ("problem", sub("truck1 - truck", "truck1 -truck"), "accept", "accept", None),
    # a '-' glued after a name belongs to it ('?t-' and 'a-' are a variable and a name)
    "dash-glued-after-a-variable": ("domain", sub("(:task get-to :parameters (?t - truck", "(:task get-to :parameters (?t- truck"), "reject", "reject", "truck"),
    # parentheses and keywords need no space around them
    "no-space-around-parentheses": ("domain", sub("(and (not (at ?t ?from)) (at ?t ?to))", "(and(not(at ?t ?from))(at ?t ?to))"), "accept", "accept", None),
    "no-space-after-a-keyword": ("domain", sub(":parameters (?t - truck ?from", ":parameters(?t - truck ?from"), "accept", "accept", None),
    "no-space-before-a-keyword": ("domain", sub("?to - location)\n    :precondition (and", "?to - location):precondition(and"), "accept", "accept", None),
    # comments
    "comment-inside-an-atom": ("domain", sub("(at ?t ?from) (road", "(at ?t ; a comment\n ?from) (road"), "accept", "accept", None),
    "comment-glued-to-a-name": ("domain", sub("(road ?from ?to))\n    :effect", "(road ?from ?to;comment\n))\n    :effect"), "accept", "accept", None),
    "comment-before-define": ("domain", lambda s: "; head\n" + s, "accept", "accept", None),
    "empty-comment-on-the-last-line": ("problem", lambda s: s + ";", "accept", "accept", None),
    "word-comment-on-the-last-line": ("problem", lambda s: s + ";x", "reject", "warn", ";x"),
    "bare-semicolon-on-the-last-line": ("problem", lambda s: s + ";;", "accept", "accept", None),
    "comment-at-end-of-file-without-newline": ("domain", lambda s: s.rstrip("\n") + " ; last", "reject", "warn", "; last"),
    "comment-at-end-of-file-with-newline": ("domain", lambda s: s.rstrip("\n") + " ; last\n", "accept", "accept", None),
    # case: PANDA's keywords are lower case; names and variables are case-sensitive there
    "upper-case-colon-keywords": ("domain", sub("(:action drive\n    :parameters", "(:ACTION drive\n    :PARAMETERS"), "reject", "warn", ":ACTION"),
    "upper-case-define": ("domain", sub("(define (domain minitransport)", "(DEFINE (domain minitransport)"), "reject", "warn", "DEFINE"),
    "mixed-case-and": ("domain", sub("(and (not (at ?t ?from)) (at ?t ?to))", "(AND (not (at ?t ?from)) (at ?t ?to))"), "reject", "warn", "AND"),
    "mixed-case-names-used-consistently": ("problem", sub("truck1", "Truck1", every=True), "accept", "accept", None),
    "mixed-case-variables-used-consistently": ("domain", sub("?from", "?From", every=True), "accept", "accept", None),
    # names and variables: a letter, then letters, digits, '-' and '_'
    "name-with-digits-dash-underscore": ("problem", sub("crate1", "crate_1-a2", every=True), "accept", "accept", None),
    "name-with-a-bar": ("problem", sub("crate1", "crate|1", every=True), "accept", "accept", None),
    "name-starting-with-an-underscore": ("problem", sub("crate1", "_crate1", every=True), "accept", "accept", None),
    "name-of-underscores": ("problem", sub("crate1", "__", every=True), "reject", "warn", "__"),
    "variable-with-a-bar": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (?p|1 - package"), "reject", "warn", "?p|1"),
    "variable-starting-with-an-underscore": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (?_p - package"), "reject", "warn", "?_p"),
    "name-with-a-dot": ("problem", sub("crate1", "crate.1", every=True), "reject", "warn", "crate.1"),
    "name-starting-with-a-digit": ("problem", sub("market", "1market", every=True), "reject", "warn", "1market"),
    "number-as-an-object-name": ("problem", sub("market", "42", every=True), "reject", "warn", "42"),
    "name-with-a-plus": ("problem", sub("crate1", "crate+1", every=True), "reject", "warn", "crate+1"),
    "name-with-a-colon-inside": ("problem", sub("crate1", "crate:1", every=True), "reject", "warn", "crate:1"),
    "name-with-a-non-ascii-letter": ("problem", sub("crate1", "crät1", every=True), "reject", "warn", "crät1"),
    "variable-with-digits-dash-underscore": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (?p_1-x - package"), "accept", "accept", None),
    "variable-with-a-dot": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (?p.1 - package"), "reject", "warn", "?p.1"),
    "variable-starting-with-a-digit": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (?1p - package"), "reject", "warn", "?1p"),
    "question-mark-alone": ("domain", sub("(:task deliver :parameters (?p - package", "(:task deliver :parameters (? - package"), "reject", "reject", "?"),
    # whitespace and line ends
    "tabs": ("domain", lambda s: s.replace("  ", "\t"), "accept", "accept", None),
    "crlf-line-ends": ("domain", lambda s: s.replace("\n", "\r\n"), "accept", "accept", None),
    "cr-line-ends": ("domain", lambda s: s.replace("\n", "\r"), "accept", "accept", None),
    "form-feed": ("domain", sub("  (:task deliver", "\f(:task deliver"), "accept", "accept", None),
    "no-newline-at-end-of-file": ("problem", lambda s: s.rstrip("\n"), "accept", "accept", None),
    "byte-order-mark": ("domain", lambda s: "\ufeff" + s, "accept", "accept", None),
    # '=' and empty lists
    "equals-glued-to-a-variable": ("domain", sub("(not (= ?from ?to))", "(not (=?from ?to))"), "accept", "accept", None),
    "equals-glued-on-both-sides": ("domain", sub("(not (= ?from ?to))", "(not(=?from ?to))"), "accept", "accept", None),
    "empty-parameter-list": ("domain", sub("(:task get-to :parameters (?t - truck ?l - location))", "(:task get-to :parameters (?t - truck ?l - location))\n  (:task noop :parameters ())\n  (:method m-noop :parameters () :task (noop) :ordered-subtasks ())"), "accept", "accept", None),
    "empty-precondition": ("domain", sub(":precondition (at ?t ?l)", ":precondition ()"), "accept", "accept", None),
    "empty-ordering-with-a-space": ("domain", sub(":ordering ()", ":ordering ( )"), "accept", "accept", None),
    "empty-ordering-and": ("domain", sub(":ordering ()", ":ordering (and)"), "accept", "accept", None),
    "empty-subtasks": ("domain", sub(":ordered-subtasks (and))", ":ordered-subtasks ())"), "accept", "accept", None),
    "empty-requirements": ("domain", sub(":typing :hierarchy :negative-preconditions :method-preconditions :equality)", ")"), "accept", "accept", None),
    "empty-init": ("problem", sub("(:init (road depot market) (road market depot) (at truck1 depot) (at crate1 depot) (at crate2 market))", "(:init)"), "accept", "accept", None),
    "empty-constants": ("domain", sub("  (:predicates", "  (:constants)\n  (:predicates"), "accept", "accept", None),
    "htn-without-parameters": ("problem", sub(":parameters () :ordered-subtasks", ":ordered-subtasks"), "accept", "accept", None),
    "htn-ordered-tasks-keyword": ("problem", sub(":ordered-subtasks (and", ":ordered-tasks (and"), "accept", "accept", None),
    "subtask-without-an-id": ("domain", sub("(and (t1 (drive ?t ?from ?to)))", "(drive ?t ?from ?to)"), "accept", "accept", None),
    "unknown-requirement-flag": ("domain", sub(":equality)", ":equality :some-extension)"), "accept", "accept", None),
    # not lexical, and read here as PDDL says (docs/grammar.md): PANDA rejects both
    "untyped-last-parameter": ("domain", sub("(:task get-to :parameters (?t - truck ?l - location))", "(:task get-to :parameters (?t - truck ?l))"), "reject", "accept", None),
    "either-as-an-object-type": ("problem", sub("truck1 - truck", "truck1 - (either truck)"), "reject", "accept", None),
    "blank-lines-everywhere": ("domain", lambda s: s.replace("\n", "\n\n\n"), "accept", "accept", None),
}


def _texts(name: str) -> tuple[str, str]:
    which, edit, _panda, _ours, _word = VARIANTS[name]
    return (edit(DOMAIN), PROBLEM) if which == "domain" else (DOMAIN, edit(PROBLEM))


def test_the_base_files_are_clean() -> None:
    report = hddl.validate(DOMAIN, PROBLEM)
    assert [d for d in report if d.severity is not hddl.Severity.INFO] == []


def test_what_panda_accepts_we_accept() -> None:
    """The table itself keeps the rule: no PANDA 'accept' is anything but 'accept' here."""
    assert all(ours == "accept" for _, _, panda, ours, _ in VARIANTS.values() if panda == "accept")


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_our_parser(name: str) -> None:
    which, _edit, _panda, ours, word = VARIANTS[name]
    domain, problem = _texts(name)
    report = hddl.validate(domain, problem)
    findings = [d for d in report if d.severity is not hddl.Severity.INFO and d.code < "H100"]
    if ours == "accept":
        assert findings == [] and not report.errors, report.to_text()
        return
    edited = domain if which == "domain" else problem
    if ours == "warn":
        assert not report.errors, report.to_text()
        assert findings and all(d.code == "H047" for d in findings), report.to_text()
        w = findings[0]
    else:
        assert report.errors, "expected a syntax error"
        w = report.errors[0]
        assert w.code == "H001", report.to_text()
    assert w.span is not None and w.span.line >= 1 and w.span.column >= 1
    assert word is not None
    # located on the word itself (a ')' or name after it, where the parser stops, for 'reject')
    assert edited.replace("\r", "\n")[w.span.start : w.span.start + len(word)] == word, (w.span, w.message)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_live_pandapiparser(name: str, tmp_path: Path) -> None:
    exe = live_panda_parser()
    domain, problem = _texts(name)
    (tmp_path / "domain.hddl").write_bytes(domain.encode("utf-8"))
    (tmp_path / "problem.hddl").write_bytes(problem.encode("utf-8"))
    run = subprocess.run(
        [exe, "-C", "domain.hddl", "problem.hddl", "out.parsed"],
        cwd=tmp_path, capture_output=True, timeout=60, check=False,
    )
    verdict = "accept" if run.returncode == 0 else "reject"
    assert verdict == VARIANTS[name][2], run.stderr.decode("utf-8", "replace")[-2000:]


def test_live_pandapiparser_accepts_the_base_files(tmp_path: Path) -> None:
    exe = live_panda_parser()
    (tmp_path / "domain.hddl").write_text(DOMAIN)
    (tmp_path / "problem.hddl").write_text(PROBLEM)
    run = subprocess.run([exe, "-C", "domain.hddl", "problem.hddl", "out.parsed"], cwd=tmp_path,
                         capture_output=True, timeout=60, check=False)
    assert run.returncode == 0, run.stderr.decode("utf-8", "replace")
