"""The evaluate, evaluate-dir and experiment commands (in-process, real planner on small
example problems)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from budgets import BUDGET

from vision2htn.cli import main

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
FIX = Path(__file__).parent / "fixtures" / "evaluate"


@pytest.fixture
def study(tmp_path: Path) -> Path:
    """The study's layout: planning_files/bw/{bw_domain.pddl, bw_predefined_tasks.pddl,
    pddl_problems/basic/} and a folder of generated domains named by their factors."""
    pf = tmp_path / "planning_files" / "bw"
    (pf / "pddl_problems" / "basic").mkdir(parents=True)
    shutil.copy(BW / "domain.pddl", pf / "bw_domain.pddl")
    shutil.copy(BW / "tasks.pddl", pf / "bw_predefined_tasks.pddl")
    for n in ("tower-of-three", "unstack-all"):
        shutil.copy(BW / "problems" / "basic" / f"{n}.pddl", pf / "pddl_problems" / "basic")
    shutil.copy(FIX / "undeclared_object.pddl", pf / "pddl_problems" / "basic")
    out = tmp_path / "outputs"
    out.mkdir()
    shutil.copy(BW / "domain.hddl", out / "bw_basic_ref_withTask_noExample.hddl")
    shutil.copy(BW / "domain.hddl", out / "bw_null_ref_noTask_noExample.hddl")
    shutil.copy(FIX / "domain_bad.hddl", out / "bw_hard_broken_noTask_withExample.hddl")
    (out / "notes.hddl").write_text("(define (domain x))")
    return tmp_path


def test_evaluate_dir_and_report(study: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = study / "eval"
    code = main(["evaluate-dir", str(study / "outputs"), "--problems",
                 str(study / "planning_files"), "-o", str(out), "--jobs", "2",
                 "--timeout", "0", "--max-nodes", str(BUDGET), "--report", "--strict-problems"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "skipped notes.hddl" in captured.err
    lines = captured.out.splitlines()
    assert lines[0].split() == ["file", "tasks", "methods", "valid", "basic", "intermediate",
                                "hard"]
    rows = {ln.split()[0]: ln.split() for ln in lines[1:4]}
    assert rows["bw_basic_ref_withTask_noExample.hddl"][3:5] == ["yes", "2/2"]
    assert rows["bw_null_ref_noTask_noExample.hddl"][3:5] == ["yes", "2/2"]
    assert rows["bw_hard_broken_noTask_withExample.hddl"][3:5] == ["no", "0/2"]
    obs = json.loads((out / "observations.json").read_text())
    assert {o["source"]: o["factors"]["visual"] for o in obs} == {
        "bw_basic_ref_withTask_noExample.hddl": "basic",
        "bw_null_ref_noTask_noExample.hddl": "null",
        "bw_hard_broken_noTask_withExample.hddl": "hard"}
    ev = json.loads((out / "evaluations" / "bw_basic_ref_withTask_noExample.json").read_text())
    statuses = {r["name"]: r["status"] for r in ev["results"]}
    assert statuses["undeclared_object"] == "flawed-problem"
    assert (out / "report.md").is_file() and (out / "report.html").is_file()
    md = (out / "report.md").read_text()
    assert "bw_hard_broken_noTask_withExample.hddl" in md
    # a rerun reuses every journal: same verdicts
    assert main(["evaluate-dir", str(study / "outputs"), "--problems",
                 f"bw={study / 'planning_files' / 'bw'}", "-o", str(out), "-q",
                 "--strict-problems"]) == 0
    assert "2/2" in capsys.readouterr().out


def test_evaluate_command(study: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pf = study / "planning_files" / "bw"
    args = ["evaluate", str(study / "outputs" / "bw_basic_ref_withTask_noExample.hddl"),
            "--problems", f"basic={pf / 'pddl_problems' / 'basic' / 'tower-of-three.pddl'}",
            "--tasks", str(pf / "bw_predefined_tasks.pddl"), "--jobs", "1", "-o",
            str(study / "one")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "basic: 1/1 solved (100%)" in out
    assert (study / "one" / "evaluation.json").is_file()
    assert len((study / "one" / "results.jsonl").read_text().splitlines()) == 1
    assert main(["report", str(study / "one")]) == 0
    md = (study / "one" / "report.md").read_text()
    assert md.startswith("# Vision2HTN evaluation: blocksworld") and "| basic | tower-of-three |" in md
    # the invalid domain: findings
    assert main(["evaluate", str(FIX / "domain_bad.hddl"), "--problems",
                 str(pf / "pddl_problems"), "--jobs", "1"]) == 1
    assert "INVALID" in capsys.readouterr().out
    # usage and I/O errors
    assert main(["evaluate", str(study / "missing.hddl"), "--problems", str(pf)]) == 2
    assert "domain file not found" in capsys.readouterr().err
    assert main(["evaluate", str(FIX / "domain_bad.hddl"), "--problems", "a", "--problems",
                 "b"]) == 2
    assert "expected LEVEL=PATH" in capsys.readouterr().err


def test_evaluate_dir_usage_errors(study: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate-dir", str(study / "nope"), "--problems", str(study)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["evaluate-dir", str(study / "outputs"), "--problems", str(study)]) == 2
    assert "neither level folders" in capsys.readouterr().err
    assert main(["evaluate-dir", str(study / "outputs"), "--problems",
                 str(study / "planning_files"), "--tasks", "bw=/no/such.pddl"]) == 2
    assert "not found" in capsys.readouterr().err


def test_experiment_command_config_errors(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "exp.toml"
    cfg.write_text('name = "x"\n[factors]\nmodels = ["htn-maker"]\nvisual = ["none"]\n'
                   '[[domains]]\nname = "bw"\ndomain = "missing.pddl"\nproblems = "p"\n')
    assert main(["experiment", str(cfg), "--check"]) == 1
    err = capsys.readouterr()
    assert "domain file not found" in err.err and "4 cells" in err.out
    assert main(["experiment", str(cfg)]) == 2
    cfg.write_text('name = "x"\n[factors\n')
    assert main(["experiment", str(cfg)]) == 2
    assert "exp.toml" in capsys.readouterr().err


def test_experiment_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "d.pddl").write_text("(define (domain d))")
    (tmp_path / "p" / "basic").mkdir(parents=True)
    cfg = tmp_path / "exp.toml"
    cfg.write_text('name = "x"\n[factors]\nmodels = ["htn-maker"]\nvisual = ["none"]\n'
                   'tasks = [false]\n[[domains]]\nname = "bw"\ndomain = "d.pddl"\n'
                   'problems = "p"\n')
    assert main(["experiment", str(cfg), "--list", "-o", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["pending bw_null_htn-maker_noTask_noExample_r1",
                   "pending bw_null_htn-maker_noTask_withExample_r1"]
    assert main(["experiment", str(cfg), "--only", "nope"]) == 2

