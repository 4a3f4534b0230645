"""A declaration missing its name (issue 12 §8): one H017 right after its keyword, the body still
read and checked, and no false finding because the declaration was dropped — a task or action
is read under the one name its uses show; otherwise, and for a method (nothing names one), under
the placeholder ``unnamed-KIND-line-N``."""

from __future__ import annotations

from test_parse_recovery import DOMAIN, _edit, _findings

from hddl import ast as A
from hddl.parsing import load

_clean = load(DOMAIN).node
assert isinstance(_clean, A.Domain)
CLEAN: A.Domain = _clean


def _domain(text: str) -> A.Domain:
    node = load(text).node
    assert isinstance(node, A.Domain)
    return node


def test_an_action_without_a_name_is_read_as_the_one_subtask_nothing_declares() -> None:
    text = _edit("(:action drive\n", "(:action\n")
    got = _findings(text)
    # before: the action dropped, so also "subtask 'drive' is neither a declared task nor an
    # action" (H115): two findings for one mistake
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H017", 35, 11)], got
    assert "the action has no name" in got[0][3] and "read as 'drive'" in got[0][3]
    d = _domain(text)
    assert d.actions == CLEAN.actions  # the name as its uses show, the body as written


def test_a_task_without_a_name_is_read_as_the_one_task_methods_decompose() -> None:
    text = _edit("(:task deliver :parameters", "(:task :parameters")
    got = _findings(text)
    # before: also H116 (m-deliver decomposes an undeclared task) and H115
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H017", 9, 9)], got
    assert "read as 'deliver'" in got[0][3]
    assert _domain(text).tasks == CLEAN.tasks


def test_a_method_without_a_name_keeps_its_body_under_a_placeholder() -> None:
    text = _edit("(:method m-drive\n", "(:method\n")
    got = _findings(text)
    # before: also H601 ("action 'drive' is used by no method"): the method was dropped
    assert [(c, ln, col) for c, ln, col, _ in got] == [("H017", 22, 11)], got
    assert "the method has no name" in got[0][3]
    d = _domain(text)
    [m] = [m for m in d.methods if m.name == "unnamed-method-line-22"]
    clean = next(x for x in CLEAN.methods if x.name == "m-drive")
    assert (m.parameters, m.task, m.task_args, m.network, m.precondition) == (
        clean.parameters, clean.task, clean.task_args, clean.network, clean.precondition,
    )


def test_the_body_of_an_unnamed_declaration_is_still_checked() -> None:
    # a mistake in the body: reported as its own syntax error; a semantic one (an undeclared
    # predicate) by the validator, because the body is kept
    text = _edit(
        "(:action drive\n    :parameters (?t - truck ?from - location ?to - location)\n"
        "    :precondition (and (at ?t ?from) (road ?from ?to))",
        "(:action\n    :parameters (?t - truck ?from - location ?to - location)\n"
        "    :precondition (and (at ?t ?from) banana (fuelled ?t))",
    )
    got = [(c, ln) for c, ln, _, _ in _findings(text)]
    assert got == [("H017", 35), ("H001", 37), ("H114", 37)], _findings(text)


def test_two_candidate_names_keep_the_placeholder() -> None:
    # two tasks missing, both with two parameters: which is which is not known, so neither is
    # guessed; the uses stay "not declared" (they are: nothing declares them)
    text = _edit("(:task deliver :parameters", "(:task :parameters")
    text = text.replace("(:task get-to :parameters", "(:task :parameters")
    got = _findings(text)
    assert [c for c, _, _, _ in got].count("H017") == 2, got
    names = {t.name for t in _domain(text).tasks}
    assert names == {"unnamed-task-line-9", "unnamed-task-line-10"}


def test_a_name_missing_before_the_parameter_list() -> None:
    text = _edit("(:task get-to :parameters (?t", "(:task (?t")
    got = _findings(text)
    assert [(c, ln) for c, ln, _, _ in got] == [("H017", 10)], got
    assert _domain(text).tasks == CLEAN.tasks
