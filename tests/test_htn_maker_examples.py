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
from vision2htn.learners.htn_maker import ReplayStatus, Trace, learn_with_report, trace_from_json
from vision2htn.learners.htn_maker.traces import goal_atoms
from vision2htn.render.demos import choose_problems, make_demos

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
LEVELS = ("basic", "intermediate", "hard")
#: the reference domains' plan lengths may be exceeded by at most this factor
PLAN_LENGTH_FACTOR = 1.5
#: every problem of every level is demonstrated (the main job's 11 Overcooked demonstrations)
ALL: dict[str, int | None] = dict.fromkeys(LEVELS)


def _inputs(example: str) -> tuple[hddl.Domain, hddl.TaskAnnotations]:
    return (hddl.parse_domain(EXAMPLES / example / "domain.pddl"),
            hddl.parse_tasks(EXAMPLES / example / "tasks.pddl"))


def _with_goal(trace: Trace, problem: Path) -> Trace:
    # the goal from the example's problem file, wherever the tests run from
    return dataclasses.replace(trace, goal=goal_atoms(hddl.parse_problem(problem)))


@pytest.fixture(scope="module")
def overcooked_demos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Trace]:
    out = tmp_path_factory.mktemp("overcooked-demos")
    make_demos(EXAMPLES / "overcooked", out=out, counts=ALL)
    traces: dict[str, Trace] = {}
    for level, problem in choose_problems(EXAMPLES / "overcooked", ALL):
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
    # a node budget, not the clock: the verdict and the plan are the same under any load
    result = hddl.plan(domain, gp, timeout=None, max_nodes=BUDGET)
    if result.plan is not None:
        report = hddl.verify(domain, gp, result.plan)
        assert report.ok, f"{problem.name}: the plan does not verify:\n{report.to_text()}"
    return result


OVERCOOKED_DEMOS = [f"{lv}/{p.stem}" for lv, p in choose_problems(EXAMPLES / "overcooked", ALL)]
#: demonstrations whose own decomposition is not yet built from their segments when learned
#: with all 11 (their replays' searches solve them; see docs/htn-maker.md)
NOT_EXPLAINED = {"intermediate/handover-both-ways", "hard/three-agents-line"}
BLOCKSWORLD_DEMOS = sorted(_blocksworld_demos())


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
    assert len(report.replays) == 11 and all(r.status is ReplayStatus.SOLVED for r in report.replays)
    # the demonstrations' own decompositions, built from their segments, verify against the
    # pruned domain: it explains them whatever a search finds
    explained = {name for name, r in zip(overcooked_demos, report.replays, strict=True) if r.explained}
    assert explained == set(overcooked_demos) - NOT_EXPLAINED
    for name, r in zip(overcooked_demos, report.replays, strict=True):
        if r.decomposition is not None:
            gp = hddl.goal_problem(report.domain, EXAMPLES / "overcooked" / "problems" / f"{name}.pddl", tasks=tasks)
            assert hddl.verify(report.domain, gp, r.decomposition).ok, name
    # the target: at most 63 methods, and at most three times the reference's
    assert len(report.domain.methods) <= min(63, 3 * len(reference.methods))
    _check_every_problem("overcooked", report.domain)


def test_blocksworld_from_the_basic_demonstrations() -> None:
    domain, tasks = _inputs("blocksworld")
    basic = [t for name, t in _blocksworld_demos().items() if name.startswith("basic/")]
    report = learn_with_report(domain, tasks, basic)
    assert len(report.domain.methods) < 63  # the learner before generalisation: 63
    # every demonstration explained by its own decomposition, verified with the pruned domain
    assert all(r.explained for r in report.replays), [r.explanation for r in report.replays]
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


#: the handover actions of the Overcooked domain (examples/overcooked/domain.pddl)
HANDOVER = ["drop-off-to-table", "pick-up-from-table"]


def test_overcooked_basic_domain_task_insertion_names_the_missing_handover(overcooked_demos: dict[str, Trace]) -> None:
    """Issue 17: from the basic demonstrations alone, task insertion on an intermediate
    problem.  No plan inserts at most 6 actions (proven: the insertion search exhausts its
    space within the node budget): every learned ``deliver-dish`` method has one cook pour the
    soup and deliver it, and no ``fetch-item`` method takes an item from a table, so no few
    inserted actions bridge the two cooks' kitchens.  What is missing is named by the semantic
    stage's finding on the same domain: the primitive actions no method uses are exactly the
    handovers (see docs/htn-maker.md for every intermediate and hard problem)."""
    from vision2htn.learning.semantic import unused_actions

    domain, tasks = _inputs("overcooked")
    basic = [t for name, t in overcooked_demos.items() if name.startswith("basic/")]
    learned = learn_with_report(domain, tasks, basic).domain
    assert sorted(unused_actions(learned)) == HANDOVER
    problem = EXAMPLES / "overcooked" / "problems" / "intermediate" / "handover-dish.pddl"
    gp = hddl.goal_problem(learned, problem, tasks=tasks)
    result = hddl.plan(learned, gp, timeout=None, max_nodes=100_000, insertion=True, max_insertions=6)
    assert result.status is hddl.PlanStatus.UNSOLVABLE, result.message
    assert "within 6 inserted actions" in result.message
