"""hddl.parse_plan: the IPC 2020 plan format."""

from __future__ import annotations

from pathlib import Path

import pytest

import hddl
from hddl import ast as A
from hddl.parsing.plan import load_plan

PLAN = """PANDA log lines
Found a plan
==>
0 pick-up a
1 stack a b

root 2
2 do-stack a b -> m-stack 0 1
<==
anything after the end
"""


def test_full_plan() -> None:
    p = hddl.parse_plan(PLAN)
    assert p.actions == [("pick-up", ("a",)), ("stack", ("a", "b"))]
    assert [s.id for s in p.steps] == [0, 1]
    assert p.roots == (2,)
    assert p.decompositions == (A.Decomposition(2, "do-stack", ("a", "b"), "m-stack", (0, 1)),)
    d = p.decompositions[0]
    assert d.span is not None and d.span.line == 8
    assert len(p) == 2


def test_missing_final_marker_is_a_warning() -> None:
    plan, report = load_plan("==>\n0 noop\nroot 1\n1 t -> m 0\n")
    assert plan is not None and len(plan) == 1
    assert [(d.code, d.severity.value) for d in report] == [("H022", "warning")]
    assert hddl.parse_plan("==>\n0 noop\nroot 1\n1 t -> m 0\n").roots == (1,)


def test_decomposition_without_children_and_primitive_only() -> None:
    p = hddl.parse_plan("==>\nroot 0\n0 task1 -> donothing\n<==\n")
    assert p.steps == () and p.decompositions[0].children == ()
    q = hddl.parse_plan("==>\n0 noop\nroot\n<==")
    assert q.roots == () and q.steps == (A.PlanStep(0, "noop"),)


@pytest.mark.parametrize(
    ("text", "code", "line", "column"),
    [
        ("no plan here", "H021", 1, 1),
        ("==>\nx noop\n<==", "H020", 2, 1),
        ("==>\n0 noop\nroot a\n<==", "H020", 3, 6),
        ("==>\n0 noop\n1 t -> \n<==", "H020", 3, 5),
        ("==>\n0 noop\n1 -> m 0\n<==", "H020", 3, 3),
        ("==>\n0 noop\n1 t -> m 0 z\n<==", "H020", 3, 12),
        ("==>\n0 noop\n0 other\n<==", "H023", 3, 1),
        ("==>\n5\n<==", "H020", 2, 1),
    ],
)
def test_errors_located(text: str, code: str, line: int, column: int) -> None:
    with pytest.raises(hddl.ParseError) as info:
        hddl.parse_plan(text)
    d = info.value.diagnostics[0]
    assert (d.code, d.span.line, d.span.column) == (code, line, column)  # type: ignore[union-attr]


def test_path_input(tmp_path: Path) -> None:
    f = tmp_path / "p.plan"
    f.write_text(PLAN)
    assert hddl.parse_plan(f).roots == (2,)
    assert hddl.parse_plan(str(f)).roots == (2,)


def _plans(corpora: Path) -> list[Path]:
    return sorted((corpora / "ipc2020/tests/ipc2020-feature-tests/plans").iterdir())


def test_feature_test_plans(corpora: Path) -> None:
    plans = {p.name: hddl.parse_plan(p) for p in _plans(corpora)}
    assert set(plans) == {"empty-methods-empty-plan.plan", "forall.plan", "only-primitive.plan", "sortof.hddl"}
    assert plans["empty-methods-empty-plan.plan"].steps == ()
    assert plans["empty-methods-empty-plan.plan"].decompositions[0].method == "donothing"
    assert plans["forall.plan"].actions == [("noop", ())]
    assert plans["forall.plan"].decompositions[0].children == (1,)
    assert plans["only-primitive.plan"].roots == (0,) and plans["only-primitive.plan"].decompositions == ()
    assert plans["sortof.hddl"].actions == [("noop", ("a",))]


def test_round_trip_with_writer(corpora: Path) -> None:
    for path in _plans(corpora):
        plan = hddl.parse_plan(path)
        assert hddl.parse_plan(hddl.write_plan(plan)) == plan
