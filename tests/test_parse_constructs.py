"""One fixture per construct (tests/fixtures/parse/constructs), each checked for the AST it
must give."""

from __future__ import annotations

from pathlib import Path

import pytest

import hddl
from hddl import ast as A
from hddl.parsing import load

FIX = Path(__file__).parent / "fixtures" / "parse" / "constructs"


def parse(name: str) -> A.Domain | A.Problem | A.TaskAnnotations:
    parsed = load(FIX / name)
    assert parsed.report.ok and not parsed.report.warnings, parsed.report.to_text()
    node = parsed.node
    assert isinstance(node, A.Domain | A.Problem | A.TaskAnnotations), node
    return node


def test_requirements() -> None:
    d = hddl.parse_domain(FIX / "requirements.hddl")
    assert d.requirements == (":strips", ":typing", ":hierarchy", ":negative-preconditions",
                              ":constraints", ":method-preconditions")


def test_types_either_multiline_implicit_object() -> None:
    d = hddl.parse_domain(FIX / "types_either_multiline.hddl")
    got = [(t.name, t.parent) for t in d.types]
    assert got[:5] == [("truck", "vehicle"), ("airplane", "vehicle"), ("vehicle", "object"),
                       ("place", "object"), ("city", A.Either(("place", "object")))]
    assert got[5][0] == "location" and got[6] == ("package", None)  # implicit object
    assert d.types[0].span is not None and d.types[0].span.line == 3


def test_constants_in_atoms() -> None:
    d = hddl.parse_domain(FIX / "constants.hddl")
    assert [repr(c) for c in d.constants] == ["table - block", "red", "green"]
    pre = d.actions[0].precondition
    assert isinstance(pre, A.And)
    assert pre.args[0] == A.Atom("on", (A.Var("?x"), A.Const("table")))


def test_functions_and_numeric_effects() -> None:
    d = hddl.parse_domain(FIX / "functions_costs.hddl")
    assert [(f.name, len(f.parameters), f.type) for f in d.functions] == [
        ("total-cost", 0, "number"), ("distance", 2, "number"), ("fuel", 1, None)]
    a = d.actions[0]
    assert a.precondition == A.Comparison(">=", A.FunctionTerm("fuel", (A.Var("?a"),)), A.Number(1))
    assert isinstance(a.effect, A.And)
    inc, dec, asg = a.effect.args
    assert inc == A.Increase(A.FunctionTerm("total-cost"),
                             A.FunctionTerm("distance", (A.Var("?a"), A.Var("?b"))), "increase")
    assert isinstance(dec, A.Increase) and dec.op == "decrease" and dec.amount == A.Number(1)
    assert isinstance(asg, A.Increase) and asg.op == "assign"
    assert asg.amount == A.BinaryOp("+", A.FunctionTerm("fuel", (A.Var("?a"),)), A.Number(2))


def test_task_with_precondition_and_effect() -> None:
    d = hddl.parse_domain(FIX / "task_annotated.hddl")
    t = d.task("get-to")
    assert t is not None
    assert t.precondition == A.Not(A.Atom("at", (A.Var("?x"),)))
    assert t.effect == A.Atom("at", (A.Var("?x"),))
    noop = d.task("noop")
    assert noop is not None and noop.parameters == () and noop.effect is None


def test_method_parts() -> None:
    d = hddl.parse_domain(FIX / "method_parts.hddl")
    m = d.method("m-go")
    assert m is not None
    assert [p.name for p in m.parameters] == ["?from", "?to"]
    assert (m.task, m.task_args) == ("go", (A.Var("?to"),))
    assert isinstance(m.precondition, A.And) and len(m.precondition.args) == 2
    net = m.network
    assert [(s.id, s.task) for s in net.subtasks] == [("t1", "drive"), ("t2", "noop"), ("t3", "noop")]
    # `(> t3 t2)` is `t2 before t3`
    assert [(o.before, o.after) for o in net.ordering] == [("t1", "t2"), ("t2", "t3")]
    assert net.constraints == A.And((A.Not(A.Equals(A.Var("?from"), A.Var("?to"))),))
    assert not net.ordered and net.is_total_order
    assert m.task_span is not None and m.task_span.line == 7
    here = d.method("m-here")
    assert here is not None and here.network.subtasks == () and here.network.ordered
    one = d.method("m-one")
    assert one is not None and one.network.ordered
    assert one.subtasks == (A.Subtask("drive", (A.Var("?to"), A.Var("?to"))),)
    tasks = d.method("m-tasks")
    assert tasks is not None and not tasks.network.ordered
    assert tasks.network.ordering == (A.Ordering("a", "b"),)
    c = d.method("m-constraint")
    assert c is not None and c.network.constraints == A.Equals(A.Var("?to"), A.Var("?to"))
    assert [m.name for m in d.methods_for("GO")] == ["m-go", "m-here", "m-one", "m-tasks", "m-constraint"]


def test_formulas() -> None:
    d = hddl.parse_domain(FIX / "formulas.hddl")
    pre = d.actions[0].precondition
    assert isinstance(pre, A.And)
    or_, imply, forall, exists, neq, and0, empty = pre.args
    assert isinstance(or_, A.Or) and isinstance(or_.args[1], A.Not)
    assert isinstance(imply, A.Imply) and imply.consequent == A.Atom("q", (A.Var("?x"), A.Const("c")))
    assert isinstance(forall, A.Forall) and forall.parameters == (A.Parameter("?z", "t"),)
    assert isinstance(exists, A.Exists) and exists.parameters == (A.Parameter("?z"),)
    assert neq == A.Not(A.Equals(A.Var("?x"), A.Var("?y")))
    assert and0 == A.And(()) and empty == A.And(())
    eff = d.actions[0].effect
    assert isinstance(eff, A.And)
    fa, when = eff.args
    assert isinstance(fa, A.Forall) and isinstance(fa.body, A.When)
    assert isinstance(when, A.When) and when.condition == A.And((A.Atom("p", (A.Var("?x"),)),))


def test_empty_formulas() -> None:
    d = hddl.parse_domain(FIX / "empty_formulas.hddl")
    for a in d.actions:
        assert a.precondition == A.And(()) and a.effect == A.And(())


def test_case_insensitive_keywords_keep_spelling() -> None:
    d = hddl.parse_domain(FIX / "case_insensitive.hddl")
    assert d.name == "Shout" and d.requirements == (":TYPING",)
    assert d.types == (A.TypeDecl("Block"),)
    assert d.task("move") is not None and d.task("move").name == "Move"  # type: ignore[union-attr]
    m = d.methods[0]
    assert m.network.ordered and m.subtasks == (A.Subtask("Pick", (A.Var("?X"),)),)
    assert d.actions[0].effect == A.Not(A.Atom("On", (A.Var("?X"),)))


def test_keyword_words_as_names() -> None:
    d = hddl.parse_domain(FIX / "keyword_names.hddl")
    assert d.name == "domain"
    assert [p.name for p in d.predicates] == ["domain", "when", "problem"]
    assert d.actions[0].name == "define"
    assert d.actions[0].effect == A.Not(A.Atom("problem"))


def test_comments_attached() -> None:
    d = hddl.parse_domain(FIX / "comments.hddl")
    assert d.comments == ("Generated by a model", "for the Blocksworld study", "header comment")
    assert d.types[0].comments == ("requirements", "the only type")
    task = d.tasks[0]
    assert task.comments == ("ROOT TASK", "ROOT TASK") and task.is_marked_root
    assert d.methods[0].comments == ("base case: nothing to do", "inside the method", "after the method")
    assert d.actions[0].comments == ("noop",)
    assert d.trailing_comments == ("the end", "; really the end")


def test_root_task_comment_on_its_line() -> None:
    d = hddl.parse_domain("(define (domain d)\n  (:task t-Make-On ; ROOT TASK\n    :parameters ()))")
    assert d.tasks[0].comments == ("ROOT TASK",) and d.tasks[0].is_marked_root


def test_problem_full() -> None:
    p = hddl.parse_problem(FIX / "problem_full.hddl")
    assert (p.name, p.domain, p.requirements) == ("p1", "transport", (":typing",))
    assert [repr(o) for o in p.objects] == [
        "truck-1 - vehicle", "city-loc-0 - location", "city-loc-1 - location",
        "p - (either package object)", "x", "y"]
    assert p.htn is not None
    assert p.htn.parameters == (A.Parameter("?v", "vehicle"),)
    assert [s.id for s in p.htn.network.subtasks] == ["task0", "task1"]
    assert p.htn.network.ordering == (A.Ordering("task0", "task1"),)
    assert p.htn.network.constraints == A.Not(A.Equals(A.Var("?v"), A.Const("truck-1")))
    assert p.init[:2] == (A.Atom("road", (A.Const("city-loc-0"), A.Const("city-loc-1"))),
                          A.Atom("at", (A.Const("truck-1"), A.Const("city-loc-0"))))
    assert p.init[2] == A.NumericAssign(A.FunctionTerm("total-cost"), A.Number(0))
    assert p.init[3] == A.NumericAssign(A.FunctionTerm("fuel", (A.Const("truck-1"),)), A.Number(10))
    assert isinstance(p.goal, A.And) and len(p.goal.args) == 2
    assert p.metric == A.Metric("minimize", A.FunctionTerm("total-cost"))
    assert p.comments == ("a problem",) and p.trailing_comments == ("trailing",)


def test_problem_ordered_tasks_and_empty_init() -> None:
    p = hddl.parse_problem(FIX / "problem_ordered.hddl")
    assert p.htn is not None and p.htn.network.ordered
    assert p.htn.network.subtasks == (A.Subtask("a"), A.Subtask("b", (A.Const("x"),)))
    assert p.init == ()


def test_plain_pddl_problem() -> None:
    p = hddl.parse_problem(FIX / "pddl_problem.pddl")
    assert p.htn is None and len(p.init) == 4 and p.objects == (A.Parameter("A"), A.Parameter("B"), A.Parameter("C"))
    assert p.goal == A.And((A.Atom("on", (A.Const("A"), A.Const("B"))),))


def test_tasks_file() -> None:
    t = hddl.parse_tasks(FIX / "tasks_file.pddl")
    assert t.name == "bw-tasks" and [x.name for x in t] == ["t-move", "t-stack"]
    assert t.tasks[0].precondition == A.And(()) and t.tasks[1].effect == A.Atom("on", (A.Var("?a"), A.Var("?b")))
    assert t.comments == ("annotated tasks",) and t.tasks[0].comments == ("move one block",)
    assert t.trailing_comments == ("done",)


def test_sortof_constraint() -> None:
    d = hddl.parse_domain(FIX / "sortof.hddl")
    assert d.methods[0].network.constraints == A.And((A.Atom("sortof", (A.Var("?b"), A.Const("A"))),))


def test_causal_links() -> None:
    d = hddl.parse_domain(FIX / "causal_links.hddl")
    assert d.methods[0].network.causal_links == (A.CausalLink("task0", A.Atom("p", (A.Var("?x"),)), "task1"),)


def test_parse_detects_kind() -> None:
    assert isinstance(hddl.parse(FIX / "problem_full.hddl"), A.Problem)
    assert isinstance(hddl.parse(FIX / "tasks_file.pddl"), A.TaskAnnotations)
    assert isinstance(hddl.parse(str(FIX / "formulas.hddl")), A.Domain)  # a str path


def test_spans_point_into_the_file() -> None:
    src = (FIX / "method_parts.hddl").read_text()
    d = hddl.parse_domain(src, filename="m.hddl")
    m = d.method("m-go")
    assert m is not None and m.span is not None
    assert (m.span.file, m.span.line, m.span.column) == ("m.hddl", 5, 3)
    assert src[m.span.start : m.span.end].startswith("(:method m-go") and src[m.span.end - 1] == ")"
    sub = m.subtasks[0]
    assert sub.span is not None and src[sub.span.start : sub.span.end] == "(t1 (drive ?from ?to))"
    arg = sub.args[0]
    assert arg.span is not None and src[arg.span.start : arg.span.end] == "?from"


@pytest.mark.parametrize("name", sorted(p.name for p in FIX.iterdir()))
def test_every_fixture_is_clean(name: str) -> None:
    if name == "case_insensitive.hddl":
        # read as written (PDDL keywords are case-insensitive), with the H047 warnings that
        # pandaPIparser, which reads keywords in lower case only, rejects it
        parsed = load(FIX / name)
        assert parsed.report.ok and parsed.node is not None, parsed.report.to_text()
        assert {d.code for d in parsed.report.warnings} == {"H047"}
        return
    parse(name)


def test_byte_order_mark_and_crlf() -> None:
    d = hddl.parse_domain("\ufeff(define (domain d)\r\n  (:action a))\r\n")
    a = d.actions[0]
    assert a.span is not None and (a.span.line, a.span.column) == (2, 3)
