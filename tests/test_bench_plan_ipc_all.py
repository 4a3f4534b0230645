"""benchmarks/plan_ipc_all.py on tiny slices of the IPC 2020 set: the rows it writes, resuming
from ``--out``, per-problem domain files and the problems left out of the corpus."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from budgets import BUDGET

from tests.conftest import require_corpora

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def bench(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    root = require_corpora()
    if not (root / "ipc2020" / "total-order" / "Transport").is_dir():
        pytest.skip(f"no IPC 2020 Transport domain under {root}")
    monkeypatch.setenv("HDDL_CORPORA", str(root))
    # the executor's workers are spawned: they import the script by name from sys.path
    monkeypatch.syspath_prepend(str(BENCH))
    import plan_ipc_all

    return plan_ipc_all


def _rows(path: Path) -> list[dict[str, Any]]:
    data = json.loads(path.read_text(encoding="utf-8"))
    rows: list[dict[str, Any]] = data["rows"]
    return rows


def test_first_transport_problem_solved_verified_and_resumed(
        bench: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rows.json"
    # a node budget and no deadline: the verdict is the same on every machine and load
    args = ["--per-domain", "1", "--only", "total-order/Transport/", "--timeout", "0",
            "--max-nodes", str(BUDGET),
            "--jobs", "1", "--out", str(out)]
    assert bench.main(args) == 0
    rows = _rows(out)
    assert [r["key"] for r in rows] == ["total-order/Transport/pfile01.hddl"]
    row = rows[0]
    assert row["status"] == "solved" and row["verified"] is True and row["length"] > 0
    if shutil.which("pandaPIparser"):
        assert row["panda_verified"] == "valid"
    else:
        assert row["panda_verified"] == "not installed"
    table = capsys.readouterr().out
    assert "| total-order | Transport | 1 | 1 | 1 |" in table

    # a second run with the same --out plans nothing and keeps the row
    assert bench.main(args) == 0
    again = _rows(out)
    assert again == rows
    assert "1 problem(s) chosen, 0 to run" in capsys.readouterr().err
    assert len(json.loads(out.read_text(encoding="utf-8"))["runs"]) == 2


def test_problem_listing(bench: ModuleType) -> None:
    root = bench.corpus()
    # natural order: s01-0, s01-1, s02-0 ... ; per-problem domain files are not problems
    elevator = bench.problems(root, 3, "total-order/Elevator-Learned-ECAI-16/")
    assert [p.problem.name for p in elevator] == ["s01-0.hddl", "s01-1.hddl", "s02-0.hddl"]
    ent = bench.problems(root, None, "total-order/Entertainment/")
    assert ent and all(not p.problem.name.endswith("-domain.hddl") for p in ent)
    assert ent[0].domain.name == f"{ent[0].problem.stem}-domain.hddl"
    # the files left out of the corpus are listed as missing, where they fall in the order
    listed = bench.missing_files(root)
    if not listed:
        pytest.skip("this corpus has no MISSING_LARGE_FILES.txt")
    key = sorted(listed)[0]
    found = [p for p in bench.problems(root, None, key) if p.key == key]
    assert found and found[0].missing is not (root / key).is_file()
    everything = bench.problems(root)
    assert sum(p.missing for p in everything) == sum(1 for k in listed if not (root / k).is_file())
    assert {p.track for p in everything} == {"total-order", "partial-order"}


def test_missing_problem_counted_not_run(
        bench: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = bench.corpus()
    absent = sorted(k for k in bench.missing_files(root) if not (root / k).is_file())
    if not absent:
        pytest.skip("every problem of this corpus is present")
    out = tmp_path / "rows.json"
    assert bench.main(["--only", absent[0], "--out", str(out)]) == 0
    rows = _rows(out)
    assert [(r["key"], r["status"]) for r in rows] == [(absent[0], "missing")]
    track, domain, _ = absent[0].split("/")
    assert f"| {track} | {domain} | 0 | 0 | 0 |" in capsys.readouterr().out


def test_cpu_clock_recorded_and_not_mixed_on_resume(
        bench: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rows.json"
    # the verdict is the node budget's (no deadline), so it does not depend on the load; the
    # clock is what the rows and the run record say and what the table's times are in
    args = ["--per-domain", "1", "--only", "total-order/Transport/", "--timeout", "0",
            "--max-nodes", str(BUDGET), "--jobs", "1", "--out", str(out), "--clock", "cpu"]
    assert bench.main(args) == 0
    data = json.loads(out.read_text(encoding="utf-8"))
    row = data["rows"][0]
    assert row["status"] == "solved" and row["clock"] == "cpu" and row["cpu_time"] >= 0
    run = data["runs"][0]
    assert run["clock"] == "cpu" and "load" in run and "load_after" in run
    table = capsys.readouterr().out
    assert "| median CPU s | max CPU s |" in table
    # rows of the CPU clock are not continued with the wall clock
    assert bench.main([*args[:-1], "wall"]) == 2
    assert "planned with --clock cpu, not --clock wall" in capsys.readouterr().err
    assert _rows(out) == data["rows"]


def test_rank_order_and_unit_limit(bench: ModuleType) -> None:
    root = bench.corpus()
    chosen = bench.problems(root, 2, "total-order/T")  # Towers, Transport
    ranked = bench.by_rank(chosen)
    assert sorted(p.key for p in ranked) == sorted(p.key for p in chosen)
    domains = [p.domain_name for p in ranked]
    assert domains == ["Towers", "Transport", "Towers", "Transport"]
    # a unit under a CPU limit is killed only after several times that limit in wall time
    assert bench.unit_limit(60, None, "cpu") == 60 * bench.LOAD_FACTOR + bench.SLACK
    assert bench.unit_limit(60, None, "wall") == 60 + bench.SLACK
