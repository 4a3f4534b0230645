"""The offline main job: demonstrations → perceived traces → HTN-Maker → valid domain →
evaluation on every problem set → report (the README's main command)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from budgets import BUDGET

import hddl
from conftest import EXAMPLES
from vision2htn.cli import main
from vision2htn.pipeline import PipelineError, run_example


@pytest.mark.slow
def test_blocksworld_offline_pipeline_solves_every_problem_set(tmp_path: Path) -> None:
    result = run_example(EXAMPLES / "blocksworld", tmp_path / "run", jobs=2, timeout=None,
                         max_nodes=BUDGET)
    assert result.ok
    assert result.learn.valid
    assert [p.parent.parent.name for p in result.demos] == ["basic"] * len(result.demos)
    assert result.evaluation is not None
    for level in ("basic", "intermediate", "hard"):
        assert result.evaluation.success_rate(level) == 1.0, level
    # the run folder holds the learned domain, the evaluation and the report
    learned = hddl.parse_domain(tmp_path / "run" / "learn" / "domain.hddl")
    assert hddl.validate(learned).ok
    assert any("learned from" in " ".join(m.comments) for m in learned.methods)
    record = json.loads((tmp_path / "run" / "pipeline.json").read_text())
    assert record["model"] == "htn-maker" and record["valid"] is True
    assert record["success"] == {"basic": 1.0, "intermediate": 1.0, "hard": 1.0}
    # every demonstration perceived from its pixels as its trace.json says
    assert [c["status"] for c in record["perception"]] == ["agrees"] * len(result.demos)
    run = json.loads((tmp_path / "run" / "learn" / "run.json").read_text())
    assert "htn-maker" in json.dumps(run)
    assert result.report is not None
    md = result.report.markdown.read_text()
    assert "100%" in md
    assert "## Learning" in md and "| learner | htn-maker |" in md and "uncover-and-move/demo.mp4" in md
    assert result.report.html.read_text().startswith("<!DOCTYPE html>") or "<html" in result.report.html.read_text()


def test_not_an_example_folder_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(PipelineError, match=r"domain\.pddl is missing"):
        run_example(tmp_path, tmp_path / "out")
    assert main(["run", str(tmp_path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "is not an example folder" in err and "Traceback" not in err


def test_unknown_level_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(PipelineError, match="unknown level"):
        run_example(EXAMPLES / "blocksworld", tmp_path / "out", levels=("expert",))
