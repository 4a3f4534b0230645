"""HTN-Maker: methods learned from traces regress correctly, lift consistently, drop subsumed
methods, and the learned domain is valid and solves problems it never saw."""

from __future__ import annotations

from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from hddl.ast import Atom, Domain, Not, Var
from vision2htn.learners.htn_maker import HTNMakerOptions, LearnerError, Trace, learn

HERE = Path(__file__).parent / "fixtures" / "htn_maker"


@pytest.fixture(scope="module")
def domain() -> Domain:
    return hddl.parse_domain(HERE / "domain.pddl")


@pytest.fixture(scope="module")
def tasks() -> hddl.TaskAnnotations:
    return hddl.parse_tasks(HERE / "tasks.pddl")


SWAP_PLAN = [("unstack", ("a", "b")), ("putdown", ("a",)), ("pickup", ("b",)), ("stack", ("b", "a"))]
TOWER_PLAN = [
    ("unstack", ("d", "c")),
    ("putdown", ("d",)),
    ("unstack", ("c", "a")),
    ("putdown", ("c",)),
    ("pickup", ("a",)),
    ("stack", ("a", "b")),
]


def _trace(name: str, plan: list[tuple[str, tuple[str, ...]]]) -> Trace:
    return Trace.from_problem(hddl.parse_problem(HERE / f"p-{name}.pddl"), plan, name)


def _heads(d: Domain, task: str) -> list[list[str]]:
    return [[s.task for s in m.network.subtasks] for m in d.methods_for(task)]


RAW = HTNMakerOptions(generalise=False, prune=False)


def test_learns_one_step_and_two_step_methods(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    # the regression itself: no merging, no pruning
    learned = learn(domain, tasks, [_trace("swap", SWAP_PLAN)], options=RAW)
    make_on = _heads(learned, "make-on")
    assert [] in make_on  # base method
    assert ["pickup", "stack"] in make_on
    m = next(m for m in learned.methods_for("make-on") if [s.task for s in m.network.subtasks] == ["pickup", "stack"])
    # the precondition is the regression of (on ?a ?b) through stack and pickup
    above, below = (t.name for t in m.task_args)
    pre = set(hddl.ast.conjuncts(m.precondition))
    assert Atom("clear", (Var(above),)) in pre and Atom("on-table", (Var(above),)) in pre
    assert Atom("hand-empty") in pre and Atom("clear", (Var(below),)) in pre
    assert all(not isinstance(x, Not) for x in pre)
    # the stack's arguments are the head's variables, in the head's order
    assert [t.name for t in m.network.subtasks[1].args] == [above, below]
    assert m.comments and "learned from swap" in m.comments[0]
    assert ["putdown"] in _heads(learned, "make-on-table")
    # merged: (make-clear ?b) is optional where (clear ?b) and (hand-empty) hold, so the
    # method that clears first covers the one that does not
    merged = _heads(learn(domain, tasks, [_trace("swap", SWAP_PLAN)]), "make-on")
    assert ["make-clear", "pickup", "stack"] in merged and ["pickup", "stack"] not in merged


def test_recursive_methods_from_task_instances(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    learned = learn(domain, tasks, [_trace("tower", TOWER_PLAN)])
    # make-clear(a) regresses through the learned instance make-clear(c): a recursive method
    assert any("make-clear" in heads[:-1] or heads[:1] == ["make-clear"] for heads in _heads(learned, "make-clear"))
    # make-on uses the make-clear instance instead of the four primitive steps
    assert ["make-clear", "pickup", "stack"] in _heads(learned, "make-on")


def test_learned_domain_is_valid_and_generalises(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    learned = learn(domain, tasks, [_trace("swap", SWAP_PLAN), _trace("tower", TOWER_PLAN)])
    report = hddl.validate(learned)
    assert report.ok, report.to_text()
    text = hddl.dumps(learned, comments=True)
    assert hddl.parse_domain(text) == learned
    # a taller tower than any demonstration: d on c on b on a, goal a on d
    problem = hddl.parse_problem(
        """(define (problem taller) (:domain bw) (:objects a b c d e - block)
        (:init (on-table a) (on b a) (on c b) (on d c) (clear d) (on-table e) (clear e) (hand-empty))
        (:goal (and (on a e))))"""
    )
    goal_problem = hddl.goal_problem(learned, problem, tasks=tasks)
    result = hddl.plan(*goal_problem if isinstance(goal_problem, tuple) else (learned, goal_problem), timeout=None, max_nodes=BUDGET)
    assert result.status is hddl.PlanStatus.SOLVED, result.message


def test_subsumed_methods_are_dropped(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    once = learn(domain, tasks, [_trace("swap", SWAP_PLAN)])
    twice = learn(domain, tasks, [_trace("swap", SWAP_PLAN), _trace("swap", SWAP_PLAN)])
    assert len(once.methods) == len(twice.methods)
    signatures = [(m.task, tuple(s.task for s in m.network.subtasks), m.precondition) for m in twice.methods]
    assert len(signatures) == len(set(signatures))


def test_bad_traces_are_reported(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    with pytest.raises(LearnerError, match="not applicable"):
        learn(domain, tasks, [_trace("swap", [("pickup", ("b",))])])
    with pytest.raises(LearnerError, match="does not declare"):
        learn(domain, tasks, [_trace("swap", [("fly", ("b",))])])


@pytest.mark.slow
def test_overcooked_learned_from_rendered_demonstrations(tmp_path: Path) -> None:
    """Learned from the Overcooked demonstrations' traces (the renderer's trace.json), the domain
    is valid and solves every basic problem, each plan verified."""
    from vision2htn.learners.htn_maker import trace_from_json
    from vision2htn.render.demos import make_demos

    example = Path(__file__).resolve().parent.parent / "examples" / "overcooked"
    make_demos(example, out=tmp_path / "demos")
    traces = [trace_from_json(p) for p in sorted((tmp_path / "demos").glob("*/*/trace.json"))]
    assert len(traces) >= 8
    domain = hddl.parse_domain(example / "domain.pddl")
    tasks = hddl.parse_tasks(example / "tasks.pddl")
    learned = learn(domain, tasks, traces)
    assert hddl.validate(learned).ok
    solved = {}
    basic = sorted(p.stem for p in (example / "problems" / "basic").glob("*.pddl"))
    assert len(basic) == 4
    for name in basic:
        problem = hddl.parse_problem(example / "problems" / "basic" / f"{name}.pddl")
        result = hddl.plan(learned, hddl.goal_problem(learned, problem, tasks=tasks), timeout=None, max_nodes=BUDGET)
        solved[name] = result.status
        if result.plan is not None:
            assert hddl.verify(learned, hddl.goal_problem(learned, problem, tasks=tasks), result.plan).ok
    assert all(s is hddl.PlanStatus.SOLVED for s in solved.values()), solved


def test_replays_are_bounded_by_expansions_not_the_clock(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    """The replay that decides what is pruned runs under a node budget: the same verdict, plan,
    node count and learned domain on every run; a budget too small to replay with is a
    reported soundness failure (NODE_LIMIT), and then nothing learned from the trace is pruned."""
    from vision2htn.learners.htn_maker import ReplayStatus, learn_with_report

    traces = [_trace("swap", SWAP_PLAN), _trace("tower", TOWER_PLAN)]
    first = learn_with_report(domain, tasks, traces)
    again = learn_with_report(domain, tasks, traces)
    assert [r.status for r in first.replays] == [ReplayStatus.SOLVED] * 2
    assert first.replays == again.replays and first.domain == again.domain
    assert all(0 < r.nodes <= HTNMakerOptions().replay_nodes for r in first.replays)
    # the tower is replayed first with what the swap's replay kept: its plan reuses them
    assert first.kept < first.merged
    starved = learn_with_report(domain, tasks, traces, options=HTNMakerOptions(replay_nodes=1))
    assert [r.status for r in starved.replays] == [ReplayStatus.FAILED] * 2
    assert all("node-limit" in r.message for r in starved.replays)
    # the search was starved, but each demonstration's own decomposition (built from its
    # segments, not searched for) verified: the learned domain explains both, and pruning
    # keeps what those decompositions use
    assert [r.explained for r in starved.replays] == [True, True] and not starved.unsound
    assert len(starved.unsolved) == 2
    assert starved.kept < starved.merged
    for trace, r in zip(traces, starved.replays, strict=True):
        assert r.decomposition is not None
        gp = _goal_problem(starved.domain, tasks, trace)
        assert hddl.verify(starved.domain, gp, r.decomposition).ok


def _goal_problem(learned: Domain, tasks: hddl.TaskAnnotations, trace: Trace) -> hddl.Problem:
    from vision2htn.learners.htn_maker.pruning import demo_problem

    problem = demo_problem(trace, learned)
    assert problem is not None
    return hddl.build_goal_problem(learned, problem, tasks=tasks).problem


def test_each_demonstration_is_explained_by_its_own_decomposition(domain: Domain, tasks: hddl.TaskAnnotations) -> None:
    """The demonstration's decomposition is built from the segments the learner recognised
    (no search), checked by the verifier against the learned domain, and survives pruning:
    the pruned domain still verifies it, with the demonstrated actions."""
    from vision2htn.learners.htn_maker import learn_with_report

    traces = [_trace("swap", SWAP_PLAN), _trace("tower", TOWER_PLAN)]
    report = learn_with_report(domain, tasks, traces)
    for trace, r in zip(traces, report.replays, strict=True):
        assert r.explained, r.explanation
        assert r.decomposition is not None
        assert sorted(r.decomposition.actions) == sorted((a, tuple(x)) for a, x in trace.actions)
        verdict = hddl.verify(report.domain, _goal_problem(report.domain, tasks, trace), r.decomposition)
        assert verdict.ok, verdict.to_text()
        # a method of the decomposition that pruning dropped would fail here: every method it
        # names is in the pruned domain
        names = {m.name for m in report.domain.methods}
        assert {d.method for d in r.decomposition.decompositions} <= names
