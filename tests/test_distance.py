"""Graded evaluation (``evaluate`` / ``evaluate-dir --distance K``): the fewest inserted actions
that solve each unsolved problem, in the evaluation, its table, the report and the figures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from budgets import BUDGET

from vision2htn import evaluate
from vision2htn.cli import main
from vision2htn.evaluation import ProblemStatus

ROOT = Path(__file__).resolve().parent.parent
OC = ROOT / "examples" / "overcooked"
GOOD = (OC / "domain.hddl").read_text()
_STEPS = """      (t1 (go-to ?a ?la))
      (t2 (drop-off-to-table ?a ?t ?la ?d))
      (t3 (go-to ?b ?lb))
      (t4 (pick-up-from-table ?b ?t ?lb ?d))
      (t5 (go-to ?b ?lx))"""
# the dish hand-over walks both cooks but never uses the table: two actions missing
SKIPS_TABLE = GOOD.replace(_STEPS, """      (t1 (go-to ?a ?la))
      (t3 (go-to ?b ?lb))
      (t5 (go-to ?b ?lx))""")
assert SKIPS_TABLE != GOOD
SETS = {"basic": [OC / "problems" / "basic" / "onion-soup-one-agent.pddl"],
        "intermediate": [OC / "problems" / "intermediate" / "handover-dish.pddl"]}


def test_distance_of_a_domain_missing_two_actions(tmp_path: Path) -> None:
    d = tmp_path / "skips.hddl"
    d.write_text(SKIPS_TABLE)
    ev = evaluate(d, SETS, tasks=OC / "tasks.pddl", jobs=1, timeout=None, max_nodes=BUDGET, distance=3)
    by = {r.name: r for r in ev.results}
    assert by["onion-soup-one-agent"].status is ProblemStatus.SOLVED and by["onion-soup-one-agent"].distance == 0
    hd = by["handover-dish"]
    assert hd.status is ProblemStatus.UNSOLVABLE and hd.distance == 2
    assert hd.inserted == ["(drop-off-to-table alex t1 a2 onion-soup) after step 15",
                           "(pick-up-from-table bob t1 b1 onion-soup) after step 15"]
    assert ev.distance == 3 and ev.mean_distance("intermediate") == 2.0 and ev.mean_distance("basic") == 0.0
    assert "mean distance 2.00" in ev.table()
    # without --distance nothing is computed
    plain = evaluate(d, SETS, tasks=OC / "tasks.pddl", jobs=1, timeout=None, max_nodes=BUDGET)
    assert plain.distance is None and all(r.distance is None for r in plain.results)
    assert plain.mean_distance("intermediate") is None


def test_distance_beyond_the_bound(tmp_path: Path) -> None:
    d = tmp_path / "skips.hddl"
    d.write_text(SKIPS_TABLE)
    ev = evaluate(d, {"intermediate": SETS["intermediate"]}, tasks=OC / "tasks.pddl", jobs=1,
                  timeout=None, max_nodes=BUDGET, distance=1)
    r = ev.results[0]
    assert r.distance is None and r.distance_note == "> 1"
    s = ev.sets[0]
    assert s.mean_distance is None and s.distance_unknown == 1


def test_evaluate_cli_distance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "skips.hddl"
    d.write_text(SKIPS_TABLE)
    rc = main(["evaluate", str(d), "--problems", f"intermediate={SETS['intermediate'][0]}",
               "--tasks", str(OC / "tasks.pddl"), "--jobs", "1", "--distance", "-o", str(tmp_path / "ev")])
    out = capsys.readouterr().out
    assert rc == 1
    assert "distance" in out and "mean distance 2.00" in out
    saved = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert saved["distance"] == 4 and saved["results"][0]["distance"] == 2


def test_evaluate_dir_distance_report_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    pf = tmp_path / "planning_files" / "overcooked"
    for level, files in SETS.items():
        (pf / "pddl_problems" / level).mkdir(parents=True)
        for f in files:
            shutil.copy(f, pf / "pddl_problems" / level)
    shutil.copy(OC / "domain.pddl", pf / "overcooked_domain.pddl")
    shutil.copy(OC / "tasks.pddl", pf / "overcooked_predefined_tasks.pddl")
    outs = tmp_path / "outputs"
    outs.mkdir()
    (outs / "overcooked_basic_ref_withTask_noExample.hddl").write_text(GOOD)
    (outs / "overcooked_basic_skips_withTask_withExample.hddl").write_text(SKIPS_TABLE)
    ev = tmp_path / "eval"
    rc = main(["evaluate-dir", str(outs), "--problems", str(tmp_path / "planning_files"), "-o", str(ev),
               "--jobs", "1", "--distance", "3"])
    assert rc == 0, capsys.readouterr().err
    assert "0/1 d=2.0" in capsys.readouterr().out
    obs = json.loads((ev / "observations.json").read_text())
    dist = {o["source"]: o["distance"] for o in obs}
    assert dist["overcooked_basic_skips_withTask_withExample.hddl"]["intermediate"] == 2.0
    assert dist["overcooked_basic_ref_withTask_noExample.hddl"]["intermediate"] == 0.0
    # the report's tables gain the distance (figures are drawn below, on their own: matplotlib
    # takes seconds per figure)
    import vision2htn.report as report

    monkeypatch.setattr(report, "write_figures", lambda obs, out: [])
    files = report.write_report(ev)
    text = files.markdown.read_text()
    assert "distance intermediate" in text and "| 2.00 |" in text


def test_distance_figure(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib", reason="the figures need the plots extra")
    from vision2htn.figures import write_figures
    from vision2htn.stats import Observation

    obs = [Observation(domain="oc", factors={"example": ex}, n_tasks=3, n_methods=5,
                       success={"intermediate": s}, distance={"intermediate": d})
           for ex, s, d in [("withExample", 0.0, 2.0), ("noExample", 1.0, 0.0)]]
    names = [f.name for f in write_figures(obs, tmp_path, factors=["example"])]
    assert names == ["counts_example", "success_example", "distance_example"]
    svg = (tmp_path / "distance_example.svg").read_text()
    assert "mean distance" in svg or "<svg" in svg
    # no distances: no distance figure
    plain = [o.model_copy(update={"distance": {}}) for o in obs]
    assert "distance_example" not in [f.name for f in write_figures(plain, tmp_path / "p", factors=["example"])]
