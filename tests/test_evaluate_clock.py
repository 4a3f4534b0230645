"""The evaluation's clock: ``clock="cpu"`` in ``vision2htn.evaluate`` / ``evaluate_dir`` /
experiments and ``--clock cpu`` on the command line count each problem's deadline in CPU
seconds of the planner's process.  No verdict here depends on the machine's speed: the
deadlines that must pass are read from a fake clock that advances per reading; the ones that
must not pass are far beyond what these problems need."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from budgets import BUDGET
from pydantic import ValidationError

from hddl.planner import limits as limits_mod
from vision2htn.cli import main
from vision2htn.config import EvaluationSettings
from vision2htn.evaluation import (
    CPU_CLOCK_FACTOR,
    Evaluation,
    EvaluationError,
    ProblemStatus,
    _hard_limit,
    _Job,
    evaluate,
)

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"


class FakeClock:
    """Advances one second at every reading."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def _problems(tmp_path: Path) -> Path:
    root = tmp_path / "problems"
    (root / "basic").mkdir(parents=True)
    shutil.copy(BW / "problems" / "basic" / "tower-of-three.pddl", root / "basic")
    return root


def _evaluate(root: Path, **kw: object) -> Evaluation:
    return evaluate(BW / "domain.hddl", root, tasks=BW / "tasks.pddl", jobs=1,
                    executor="inline", **kw)  # type: ignore[arg-type]


def test_cpu_clock_reaches_the_planner_and_is_recorded(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    root = _problems(tmp_path)
    out = tmp_path / "eval.jsonl"
    # a CPU clock that passes any deadline of less than a second at its second reading: the
    # planner, run in this process (inline), must time out, so the clock reached it
    monkeypatch.setitem(limits_mod.CLOCKS, "cpu", FakeClock())
    ev = _evaluate(root, timeout=0.5, clock="cpu", out=out)
    assert [r.status for r in ev.results] == [ProblemStatus.TIMEOUT], ev.table()
    assert ev.clock == "cpu" and ev.limits() == "timeout 0.5 CPU s"
    assert Evaluation.model_validate_json(ev.to_json()).clock == "cpu"
    # the clock is part of the resume key: a wall-clock evaluation does not reuse that row
    monkeypatch.undo()
    wall = _evaluate(root, timeout=600, max_nodes=BUDGET, out=out)
    assert [r.status for r in wall.results] == [ProblemStatus.SOLVED]
    assert wall.clock == "wall" and wall.limits() == f"{BUDGET} nodes, timeout 600 s"
    # and a CPU-clock evaluation with the real clock solves it (600 CPU seconds are far more
    # than it needs on any machine; the node budget bounds the run besides)
    cpu = _evaluate(root, timeout=600, max_nodes=BUDGET, clock="cpu")
    assert [r.status for r in cpu.results] == [ProblemStatus.SOLVED]


def test_bad_clock_choices() -> None:
    with pytest.raises(EvaluationError, match="unknown clock 'sundial'"):
        evaluate(BW / "domain.hddl", {"basic": []}, clock="sundial")  # type: ignore[arg-type]
    with pytest.raises(EvaluationError, match="clock='cpu' is for the embedded planner"):
        evaluate(BW / "domain.hddl", {"basic": []}, planner="panda", clock="cpu")
    with pytest.raises(ValidationError, match="clock = 'cpu' is for the embedded planner"):
        EvaluationSettings(planner="panda", clock="cpu")
    # configs without the clock keep their digests: the default is not written
    assert "clock" not in EvaluationSettings().model_dump()
    assert EvaluationSettings(clock="cpu").model_dump()["clock"] == "cpu"


def _job(clock: str) -> _Job:
    return _Job(index=0, level="basic", problem="p.pddl", domain_text="", domain_file=None,
                digest="", tasks_text=None, tasks_file=None, pddl_text=None, pddl_file=None,
                roots="auto", planner="embedded", timeout=10, memory_mb=None,
                check_only=False, key="k", clock=clock)  # type: ignore[arg-type]


def test_the_outside_backstop_is_wider_for_cpu_seconds() -> None:
    # the backstop is wall time: a worker waiting for a core must use its CPU time up first
    assert _hard_limit(_job("wall"), 30) == 45
    assert _hard_limit(_job("cpu"), 30) == 10 * 1.5 * CPU_CLOCK_FACTOR + 30


def test_cli_clock(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = _problems(tmp_path)
    args = ["evaluate", str(BW / "domain.hddl"), "--problems", str(root), "--tasks",
            str(BW / "tasks.pddl"), "--jobs", "1", "--json", "--timeout", "600",
            "--max-nodes", str(BUDGET), "--clock", "cpu"]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["clock"] == "cpu" and doc["results"][0]["status"] == "solved"
    for command in ("evaluate", "evaluate-dir"):
        target = str(BW / "domain.hddl") if command == "evaluate" else str(tmp_path)
        assert main([command, target, "--problems", str(root), "--planner", "panda",
                     "--clock", "cpu"]) == 2
        assert "--clock cpu is for the embedded planner" in capsys.readouterr().err
