"""End to end over real HTTP: frames of a rendered Blocksworld demonstration -> learn (the
fake server serves a broken domain, then a correct one) -> the planner solves the example
problems with the learned domain."""

from __future__ import annotations

from pathlib import Path

import pytest
from budgets import BUDGET
from fake_llm_server import FakeLLMServer, text

import hddl
from vision2htn.learning import LearnStatus, learn
from vision2htn.transport import Transport

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
PLAN = [
    ("unstack", ["C", "B"]),
    ("putdown", ["C"]),
    ("unstack", ["B", "A"]),
    ("stack", ["B", "C"]),
    ("pickup", ["A"]),
    ("stack", ["A", "B"]),
]


@pytest.mark.slow
def test_demonstration_to_learned_domain_that_solves_the_example_problems(tmp_path: Path) -> None:
    render = pytest.importorskip("vision2htn.render")
    demo = render.render_plan(
        BW / "domain.pddl", BW / "problems" / "basic" / "reverse-three.pddl", PLAN, tmp_path / "demo", size=(320, 240)
    )
    good = (BW / "domain.hddl").read_text()
    broken = good.replace("(:task grab :parameters (?x - block))", "")
    with FakeLLMServer([text("```\n" + broken + "\n```"), text(good)]) as srv:
        t = Transport(cache_mode="off", env={"OPENAI_API_KEY": "sk-e2e"}, base_urls={"openai": srv.base_url()})
        result = learn(
            [demo.video], BW / "domain.pddl", tasks=BW / "tasks.pddl", model="openai:gpt-4o",
            keyframes=True, transport=t, out_dir=tmp_path / "run", semantic_max_nodes=BUDGET,
        )
        t.close()
        # keyframes: one frame per still state of the demonstration (7 states)
        assert 2 <= len(srv.requests[0].images) <= 12
    # the rendered demonstration has a trace.json: the semantic stage checked that the repaired
    # domain explains it
    assert result.status is LearnStatus.CONSISTENT and result.domain is not None
    assert result.attempts[-1].semantic is not None and result.attempts[-1].semantic.lines == [
        "trace demo: explained (6 steps)"]
    tasks = hddl.parse_tasks((BW / "tasks.pddl").read_text())
    problems = sorted((BW / "problems" / "basic").glob("*.pddl"))
    assert problems
    for path in problems:
        pddl_problem = hddl.parse_problem(path.read_text())
        problem = hddl.goal_problem(result.domain, pddl_problem, tasks=tasks, roots="auto")
        outcome = hddl.plan(result.domain, problem, timeout=None, max_nodes=BUDGET)
        assert outcome.status is hddl.PlanStatus.SOLVED, (path.name, outcome.status)
