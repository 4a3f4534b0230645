"""The evaluation's search budget (issue 12, "a suite independent of load"): ``max_nodes`` per
problem in ``vision2htn.evaluate`` / ``evaluate_dir`` / experiments and ``--max-nodes`` on the
command line; NODE_LIMIT is its own status, distinct from TIMEOUT; without a deadline every
verdict and node count is the machine's speed's business no more."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from budgets import BUDGET

from vision2htn.cli import main
from vision2htn.config import EvaluationSettings, ExperimentConfig
from vision2htn.evaluation import (
    BUDGET_BACKSTOP_MIN,
    Evaluation,
    EvaluationError,
    ProblemStatus,
    _hard_limit,
    _Job,
    evaluate,
    read_jsonl,
)

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"


def _problems(tmp_path: Path, names: tuple[str, ...] = ("tower-of-three", "reverse-three")) -> Path:
    root = tmp_path / "problems"
    (root / "basic").mkdir(parents=True)
    for n in names:
        shutil.copy(BW / "problems" / "basic" / f"{n}.pddl", root / "basic")
    return root


def _evaluate(tmp_path: Path, **kw: object) -> Evaluation:
    return evaluate(BW / "domain.hddl", _problems(tmp_path), tasks=BW / "tasks.pddl",
                    pddl_domain=BW / "domain.pddl", jobs=1, executor="inline", **kw)  # type: ignore[arg-type]


def test_a_budget_without_a_deadline_gives_the_same_run_every_time(tmp_path: Path) -> None:
    one = _evaluate(tmp_path / "1", timeout=None, max_nodes=BUDGET)
    two = _evaluate(tmp_path / "2", timeout=None, max_nodes=BUDGET)
    assert [r.status for r in one.results] == [ProblemStatus.SOLVED] * 2, one.table()
    assert one.timeout is None and one.max_nodes == BUDGET
    assert one.limits() == f"{BUDGET} nodes, no deadline"
    assert ([(r.name, r.stats["nodes_expanded"], r.plan) for r in one.results]
            == [(r.name, r.stats["nodes_expanded"], r.plan) for r in two.results])


def test_a_used_up_budget_is_node_limit_not_timeout(tmp_path: Path) -> None:
    need = max(r.stats["nodes_expanded"] for r in
               _evaluate(tmp_path / "full", timeout=None, max_nodes=BUDGET).results)
    assert need > 1
    ev = _evaluate(tmp_path / "cut", timeout=None, max_nodes=1)
    statuses = {r.status for r in ev.results}
    assert ProblemStatus.NODE_LIMIT in statuses and ProblemStatus.TIMEOUT not in statuses
    cut = next(r for r in ev.results if r.status is ProblemStatus.NODE_LIMIT)
    assert "within 1 expansions" in cut.message and cut.stats["nodes_expanded"] == 2
    # it counts against the domain, like a timeout
    assert cut.status.counted and ev.sets[0].statuses.get("node-limit", 0) >= 1
    assert ev.success_rate("basic") is not None and ev.success_rate("basic") < 1.0  # type: ignore[operator]
    # the record round-trips with the budget and the status
    again = Evaluation.model_validate_json(ev.to_json())
    assert again.max_nodes == 1 and ProblemStatus.NODE_LIMIT in {r.status for r in again.results}
    assert "node-limit" in ev.table()


def test_the_budget_is_part_of_the_resume_key(tmp_path: Path) -> None:
    out = tmp_path / "eval.jsonl"
    root = _problems(tmp_path, ("tower-of-three",))
    kw: dict[str, object] = {"tasks": BW / "tasks.pddl", "jobs": 1, "executor": "inline",
                             "out": out, "timeout": None}
    small = evaluate(BW / "domain.hddl", root, max_nodes=1, **kw)  # type: ignore[arg-type]
    assert small.results[0].status is ProblemStatus.NODE_LIMIT
    # another budget is another evaluation: not reused from the journal
    big = evaluate(BW / "domain.hddl", root, max_nodes=BUDGET, **kw)  # type: ignore[arg-type]
    assert big.results[0].status is ProblemStatus.SOLVED
    # the same budget again is reused (nothing planned: the very same record)
    same = evaluate(BW / "domain.hddl", root, max_nodes=BUDGET, **kw)  # type: ignore[arg-type]
    assert same.results[0] == big.results[0]
    assert {r["status"] for r in read_jsonl(out)} == {"node-limit", "solved"}


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"timeout": None}, "needs a search budget"),
        ({"timeout": 0}, "more than 0 s"),
        ({"timeout": -1, "max_nodes": 10}, None),  # <= 0 with a budget: no deadline
        ({"max_nodes": 0}, "at least 1"),
        ({"max_nodes": 10, "planner": "panda"}, "only a time limit"),
    ],
)
def test_limits_are_checked(tmp_path: Path, kw: dict[str, object], needle: str | None) -> None:
    if needle is None:
        ev = evaluate(BW / "domain.hddl", {"basic": []}, **kw)  # type: ignore[arg-type]
        assert ev.timeout is None and ev.max_nodes == 10
        return
    with pytest.raises(EvaluationError, match=needle):
        evaluate(BW / "domain.hddl", {"basic": []}, **kw)  # type: ignore[arg-type]


def _job(timeout: float | None, max_nodes: int | None, distance: int | None = None) -> _Job:
    return _Job(index=0, level="basic", problem="p.pddl", domain_text="", domain_file=None,
                digest="", tasks_text=None, tasks_file=None, pddl_text=None, pddl_file=None,
                roots="auto", planner="embedded", timeout=timeout, memory_mb=None,
                check_only=False, key="k", max_nodes=max_nodes, distance=distance)


def test_the_outside_backstop_of_a_budget_run_is_a_hang_guard_only() -> None:
    assert _hard_limit(_job(10, None), 30) == 45
    assert _hard_limit(_job(10, 5, distance=2), 30) == 60
    # no deadline: the budget at 200 expansions a second (machines do 10,000s), never
    # less than a quarter of an hour
    assert _hard_limit(_job(None, 1_000), 0) == 1.5 * BUDGET_BACKSTOP_MIN
    assert _hard_limit(_job(None, BUDGET), 0) == 1.5 * max(BUDGET_BACKSTOP_MIN, BUDGET / 200)


def test_cli_max_nodes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = _problems(tmp_path, ("tower-of-three",))
    args = ["evaluate", str(BW / "domain.hddl"), "--problems", str(root), "--tasks",
            str(BW / "tasks.pddl"), "--jobs", "1", "--json", "--timeout", "0"]
    assert main([*args, "--max-nodes", "1", "-o", str(tmp_path / "ev")]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_nodes"] == 1 and doc["timeout"] is None
    assert doc["results"][0]["status"] == "node-limit"
    # the report names the limits and the status
    assert main(["report", str(tmp_path / "ev")]) == 0
    capsys.readouterr()
    report = (tmp_path / "ev" / "report.md").read_text(encoding="utf-8")
    assert "1 nodes, no deadline per problem" in report and "node-limit" in report
    assert main([*args, "--max-nodes", str(BUDGET)]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["status"] == "solved"


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--timeout", "0"], "only with --max-nodes"),
        (["--max-nodes", "0"], "--max-nodes must be at least 1"),
        (["--max-nodes", "9", "--planner", "panda"], "only --timeout"),
        (["--memory-mb", "0"], "--memory-mb must be at least 1"),
    ],
)
def test_cli_rejects_bad_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                extra: list[str], needle: str) -> None:
    for command in ("evaluate", "evaluate-dir"):
        target = str(BW / "domain.hddl") if command == "evaluate" else str(tmp_path)
        assert main([command, target, "--problems", str(tmp_path), *extra]) == 2
        assert needle in capsys.readouterr().err


def test_evaluate_dir_passes_the_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "outputs"
    out.mkdir()
    shutil.copy(BW / "domain.hddl", out / "bw_null_ref_withTask_noExample.hddl")
    root = _problems(tmp_path, ("tower-of-three",))
    assert main(["evaluate-dir", str(out), "--problems", f"bw={root}", "--tasks",
                 f"bw={BW / 'tasks.pddl'}", "--jobs", "1", "--timeout", "0", "--max-nodes", "1",
                 "-o", str(tmp_path / "ev"), "-q"]) == 0
    capsys.readouterr()
    ev = Evaluation.read(tmp_path / "ev" / "evaluations" / "bw_null_ref_withTask_noExample.json")
    assert ev.max_nodes == 1 and ev.timeout is None
    assert ev.results[0].status is ProblemStatus.NODE_LIMIT


# ------------------------------------------------------------------ experiments

_CONFIG = {"domains": [{"name": "bw", "domain": "d.pddl", "problems": "p"}],
           "factors": {"models": ["htn-maker"], "visual": ["none"]}}


def test_experiment_evaluation_table_takes_the_budget() -> None:
    cfg = ExperimentConfig.model_validate({**_CONFIG, "evaluation": {"timeout": 0,
                                                                     "max_nodes": 50_000,
                                                                     "memory_mb": 500}})
    assert cfg.evaluation.deadline is None and cfg.evaluation.max_nodes == 50_000
    assert cfg.evaluation.memory_mb == 500
    with pytest.raises(ValueError, match="needs max_nodes"):
        EvaluationSettings(timeout=0)
    with pytest.raises(ValueError, match="only a timeout"):
        EvaluationSettings(planner="panda", max_nodes=5)
    with pytest.raises(ValueError, match="greater than or equal to 1"):
        EvaluationSettings(max_nodes=0)


def test_experiment_digest_is_unchanged_without_the_new_limits() -> None:
    """Run folders of configs written before the budget existed keep their digest: the new
    keys appear in the dump only when set."""
    cfg = ExperimentConfig.model_validate(_CONFIG)
    assert cfg.model_dump(mode="json")["evaluation"] == {
        "planner": "embedded", "timeout": 60.0, "roots": "auto", "jobs": None}
    budget = ExperimentConfig.model_validate({**_CONFIG, "evaluation": {"max_nodes": 7}})
    assert budget.model_dump(mode="json")["evaluation"]["max_nodes"] == 7
    assert budget.digest() != cfg.digest()


def test_experiment_hands_the_budget_to_the_evaluator(tmp_path: Path) -> None:
    from vision2htn.experiment import EvaluationRequest, evaluate_cell

    seen: dict[str, object] = {}

    def fake_evaluate(*args: object, **kw: object) -> str:
        seen.update(kw)
        return "ev"

    import vision2htn.experiment as experiment

    cfg = ExperimentConfig.model_validate(_CONFIG)
    req = EvaluationRequest(cell=cfg.cells()[0], spec=cfg.domains[0], domain_file=tmp_path / "d",
                            tasks=None, planner="embedded", timeout=None, roots="auto", jobs=1,
                            journal=tmp_path / "j", max_nodes=123, memory_mb=77)
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(experiment, "evaluate", fake_evaluate)
        assert evaluate_cell(req) == "ev"  # type: ignore[comparison-overlap]
    finally:
        mp.undo()
    assert (seen["timeout"], seen["max_nodes"], seen["memory_mb"]) == (None, 123, 77)
