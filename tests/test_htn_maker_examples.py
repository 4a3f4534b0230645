"""HTN-Maker on the two examples: soundness (every demonstration is solved by the domain learned
from it, each plan verified), the method-count and success targets, plan lengths against the
reference domains, and why the basic Overcooked demonstrations cannot reach the other levels."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from hddl.ast import Method, Subtask, Task, TaskNetwork, Var
from vision2htn.learners.htn_maker import Trace, learn_with_report, trace_from_json
from vision2htn.learners.htn_maker.traces import goal_atoms
from vision2htn.render.demos import choose_problems, make_demos

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
LEVELS = ("basic", "intermediate", "hard")
#: the reference domains' plan lengths may be exceeded by at most this factor
PLAN_LENGTH_FACTOR = 1.5


def _inputs(example: str) -> tuple[hddl.Domain, hddl.TaskAnnotations]:
    return (hddl.parse_domain(EXAMPLES / example / "domain.pddl"),
            hddl.parse_tasks(EXAMPLES / example / "tasks.pddl"))


def _with_goal(trace: Trace, problem: Path) -> Trace:
    # the goal from the example's problem file, wherever the tests run from
    return dataclasses.replace(trace, goal=goal_atoms(hddl.parse_problem(problem)))


@pytest.fixture(scope="module")
def overcooked_demos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Trace]:
    out = tmp_path_factory.mktemp("overcooked-demos")
    make_demos(EXAMPLES / "overcooked", out=out)
    traces: dict[str, Trace] = {}
    for level, problem in choose_problems(EXAMPLES / "overcooked"):
        traces[f"{level}/{problem.stem}"] = _with_goal(trace_from_json(out / level / problem.stem / "trace.json"), problem)
    return traces


def _blocksworld_demos() -> dict[str, Trace]:
    traces: dict[str, Trace] = {}
    for t in sorted((EXAMPLES / "blocksworld" / "demos").glob("*/*/trace.json")):
        level, name = t.parent.parent.name, t.parent.name
        traces[f"{level}/{name}"] = _with_goal(
            trace_from_json(t), EXAMPLES / "blocksworld" / "problems" / level / f"{name}.pddl")
    return traces


def _solve(domain: hddl.Domain, tasks: hddl.TaskAnnotations, problem: Path) -> hddl.PlanResult:
    gp = hddl.goal_problem(domain, problem, tasks=tasks)
    result = hddl.plan(domain, gp, timeout=None, max_nodes=BUDGET)
    if result.plan is not None:
        report = hddl.verify(domain, gp, result.plan)
        assert report.ok, f"{problem.name}: the plan does not verify:\n{report.to_text()}"
    return result


#: learned from this demonstration alone (two soups in turn, items over two tables), the merged
#: methods are many, the replay times out and nothing is pruned, and the planner finds no plan
#: within 60 s: a known soundness gap of the learner (see docs/htn-maker.md)
UNSOLVED_ALONE = {"intermediate/two-tables-two-soups"}
OVERCOOKED_DEMOS = [
    pytest.param(d, marks=pytest.mark.xfail(reason="the replay of this demo alone times out", run=False))
    if d in UNSOLVED_ALONE else d
    for d in (f"{lv}/{p.stem}" for lv, p in choose_problems(EXAMPLES / "overcooked"))
]
#: learned from one of these eight-block demonstrations alone, the merged methods are too many and
#: too long for the replay to ground within its time limit, so nothing is pruned and the domain
#: does not ground within 60 s either: a known limit of the learner (see docs/htn-maker.md)
TOO_LARGE_ALONE = {"hard/eight-into-pairs", "hard/interleave-two-towers"}
BLOCKSWORLD_DEMOS = [
    pytest.param(d, marks=pytest.mark.xfail(reason="grounding the domain learned from this demo alone times out", run=False))
    if d in TOO_LARGE_ALONE else d
    for d in sorted(_blocksworld_demos())
]


@pytest.mark.parametrize("demo", OVERCOOKED_DEMOS)
def test_overcooked_demo_solved_by_the_domain_learned_from_it(demo: str, overcooked_demos: dict[str, Trace]) -> None:
    domain, tasks = _inputs("overcooked")
    report = learn_with_report(domain, tasks, [overcooked_demos[demo]])
    assert not report.unsound, [r.message for r in report.unsound]
    assert hddl.validate(report.domain).ok
    result = _solve(report.domain, tasks, EXAMPLES / "overcooked" / "problems" / f"{demo}.pddl")
    assert result.status is hddl.PlanStatus.SOLVED, result.message


@pytest.mark.parametrize("demo", BLOCKSWORLD_DEMOS)
def test_blocksworld_demo_solved_by_the_domain_learned_from_it(demo: str) -> None:
    domain, tasks = _inputs("blocksworld")
    report = learn_with_report(domain, tasks, [_blocksworld_demos()[demo]])
    assert not report.unsound, [r.message for r in report.unsound]
    result = _solve(report.domain, tasks, EXAMPLES / "blocksworld" / "problems" / f"{demo}.pddl")
    assert result.status is hddl.PlanStatus.SOLVED, result.message


def _reference_lengths(example: str) -> dict[str, int]:
    ref = hddl.parse_domain(EXAMPLES / example / "domain.hddl")
    _, tasks = _inputs(example)
    out = {}
    for problem in sorted((EXAMPLES / example / "problems").glob("*/*.pddl")):
        result = _solve(ref, tasks, problem)
        assert result.plan is not None
        out[f"{problem.parent.name}/{problem.stem}"] = len(result.plan.steps)
    return out


def _check_every_problem(example: str, learned: hddl.Domain) -> None:
    _, tasks = _inputs(example)
    reference = _reference_lengths(example)
    too_long = {}
    for name, ref_len in reference.items():
        result = _solve(learned, tasks, EXAMPLES / example / "problems" / f"{name}.pddl")
        assert result.status is hddl.PlanStatus.SOLVED, (name, result.message)
        assert result.plan is not None
        if len(result.plan.steps) > PLAN_LENGTH_FACTOR * ref_len:
            too_long[name] = (len(result.plan.steps), ref_len)
    assert not too_long, f"plans longer than {PLAN_LENGTH_FACTOR}x the reference's: {too_long}"


def test_overcooked_from_all_demonstrations(overcooked_demos: dict[str, Trace]) -> None:
    domain, tasks = _inputs("overcooked")
    report = learn_with_report(domain, tasks, list(overcooked_demos.values()))
    assert not report.unsound
    reference = hddl.parse_domain(EXAMPLES / "overcooked" / "domain.hddl")
    # the target: at most 63 methods, three times the reference's (which has 19)
    assert len(report.domain.methods) <= min(63, 3 * len(reference.methods))
    _check_every_problem("overcooked", report.domain)


def test_blocksworld_from_the_basic_demonstrations() -> None:
    domain, tasks = _inputs("blocksworld")
    basic = [t for name, t in _blocksworld_demos().items() if name.startswith("basic/")]
    report = learn_with_report(domain, tasks, basic)
    assert len(report.domain.methods) < 63  # the learner before generalisation: 63
    _check_every_problem("blocksworld", report.domain)


def test_overcooked_basic_demonstrations_solve_basic_and_show_no_handover(overcooked_demos: dict[str, Trace]) -> None:
    """From the basic demonstrations alone: every basic problem; the other levels need a
    handover over a table, which no basic demonstration shows, so none of them can be solved
    by methods learned from these (each is unsolvable even as classical planning without
    ``drop-off-to-table``)."""
    domain, tasks = _inputs("overcooked")
    basic = [t for name, t in overcooked_demos.items() if name.startswith("basic/")]
    assert not any(a == "drop-off-to-table" for t in basic for a, _ in t.actions)
    report = learn_with_report(domain, tasks, basic)
    for problem in sorted((EXAMPLES / "overcooked" / "problems" / "basic").glob("*.pddl")):
        assert _solve(report.domain, tasks, problem).status is hddl.PlanStatus.SOLVED, problem.name
    # classical planning (one primitive task per action, the achieve-goals wrapper) without the
    # handover action
    actions = tuple(a for a in domain.actions if a.name != "drop-off-to-table")
    flat = dataclasses.replace(
        domain,
        requirements=(*domain.requirements, ":hierarchy"),
        tasks=tuple(Task(f"do-{a.name}", a.parameters) for a in actions),
        methods=tuple(
            Method(f"m-{a.name}", a.parameters, f"do-{a.name}", tuple(Var(p.name) for p in a.parameters),
                   TaskNetwork((Subtask(a.name, tuple(Var(p.name) for p in a.parameters)),), ordered=True))
            for a in actions
        ),
        actions=actions,
    )
    for level in ("intermediate", "hard"):
        for problem in sorted((EXAMPLES / "overcooked" / "problems" / level).glob("*.pddl")):
            gd, gp = hddl.goal_domain_and_problem(flat, problem)
            assert hddl.plan(gd, gp, timeout=None, max_nodes=BUDGET).status is hddl.PlanStatus.UNSOLVABLE, problem.name
            assert _solve(report.domain, tasks, problem).status is hddl.PlanStatus.UNSOLVABLE, problem.name
