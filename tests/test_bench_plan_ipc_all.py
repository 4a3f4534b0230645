"""benchmarks/plan_ipc_all.py on tiny slices of the IPC 2020 set: the rows it writes, resuming
from ``--out``, per-problem domain files and the problems left out of the corpus; ``--panda-only``
(refused without the whole chain, rows from the real chain's recorded output) and ``--compare``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from budgets import BUDGET

from tests.conftest import require_corpora, require_transcripts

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


# ------------------------------------------------------------------ PANDA's chain alone


def test_panda_only_needs_the_whole_chain(
        bench: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    # a variable naming a missing file is never silently replaced by PATH: the tool is missing
    monkeypatch.setenv("HDDL_PANDA_GROUNDER", str(tmp_path / "no-grounder"))
    monkeypatch.setenv("HDDL_PANDA_ENGINE", str(tmp_path / "no-engine"))
    # the parser is present (CI ships it; a user's clone may not have it on PATH)
    parser = tmp_path / "pandaPIparser"
    parser.write_text("#!/bin/sh\nexit 0\n")
    parser.chmod(0o755)
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(parser))
    out = tmp_path / "panda.json"
    assert bench.main(["--panda-only", "--per-domain", "1", "--only", "total-order/Transport/",
                       "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not found: pandaPIgrounder, pandaPIengine" in err
    assert not out.exists()  # nothing run, nothing written


def _replay_chain(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, case: Path) -> Path:
    """The stand-ins of tests/replay_tool.py for the chain, replaying ``case``; the call log."""
    import stat
    import sys

    replay = Path(__file__).with_name("replay_tool.py")
    bin_dir = tmp_path / "replay-bin"
    bin_dir.mkdir()
    for tool in ("pandaPIparser", "pandaPIgrounder", "pandaPIengine"):
        exe = bin_dir / tool
        exe.write_text(f"#!{sys.executable}\nimport sys\nsys.path.insert(0, {str(replay.parent)!r})\n"
                       "from replay_tool import main\nmain()\n")
        exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
        monkeypatch.setenv(f"HDDL_PANDA_{tool[len('pandaPI'):].upper()}", str(exe))
    log = tmp_path / "calls.jsonl"
    monkeypatch.setenv("HDDL_REPLAY_CASE", str(case))
    monkeypatch.setenv("HDDL_REPLAY_LOG", str(log))
    return log


def test_panda_row_from_the_real_chains_output(
        bench: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A --panda-only row, on what the real parser, grounder and engine printed for IPC 2020
    Snake pb01 (the recorded engine call had ``-t 60``, so the engine's -t is pinned to it)."""
    import functools

    from hddl.backends import panda

    case = require_transcripts() / "ipc-two-snake"
    log = _replay_chain(tmp_path, monkeypatch, case)
    monkeypatch.setattr(panda, "plan", functools.partial(panda.plan, search_seconds=60))
    row = bench.run_one({"domain": str(case / "domain.hddl"), "problem": str(case / "problem.hddl"),
                         "timeout": 60, "clock": "cpu", "planner": "panda"})
    assert row["planner"] == "panda" and row["clock"] == "cpu"
    assert row["status"] == "solved", row["message"]
    assert row["verified"] is True and row["length"] > 0
    # both times are kept: the wall time and the CPU time of the tools (here the stand-ins)
    assert row["time"] > 0 and row["cpu_time"] > 0
    assert row["panda_verified"] in {v.value for v in panda.Verdict}
    calls = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    assert [c["tool"] for c in calls[:4]] == ["pandaPIparser", "pandaPIgrounder", "pandaPIengine",
                                             "pandaPIparser"]
    assert all(not c["problems"] for c in calls[:4])


def test_panda_only_refuses_an_out_of_the_other_planner(
        bench: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    _replay_chain(tmp_path, monkeypatch, require_transcripts() / "ipc-two-snake")
    out = tmp_path / "ours.json"
    row = {"key": "total-order/Transport/pfile01.hddl", "track": "total-order",
           "domain": "Transport", "file": "pfile01.hddl", "status": "solved", "clock": "wall"}
    bench.write_rows(out, [row], [])
    before = out.read_text(encoding="utf-8")
    assert bench.main(["--panda-only", "--per-domain", "1", "--only", "total-order/Transport/",
                       "--out", str(out)]) == 2
    assert "planned by hddl (without --panda-only), not panda" in capsys.readouterr().err
    assert out.read_text(encoding="utf-8") == before


def test_compare_table_of_two_files(
        bench: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def row(key: str, status: str, **extra: Any) -> dict[str, Any]:
        track, domain, file = key.split("/")
        return {"key": key, "track": track, "domain": domain, "file": file, "status": status,
                **extra}

    ours = [row("total-order/Snake/p1.hddl", "solved", verified=True),
            row("total-order/Snake/p2.hddl", "solved", verified=False),  # refuted: not solved
            row("total-order/Snake/p3.hddl", "timeout"),
            row("total-order/Snake/p4.hddl", "solved", verified=True),   # PANDA has not run it
            row("partial-order/UM-Translog/p1.hddl", "solved", verified=True),
            row("partial-order/UM-Translog/p2.hddl", "missing")]
    panda = [row("total-order/Snake/p1.hddl", "solved", planner="panda", verified=True),
             row("total-order/Snake/p2.hddl", "solved", planner="panda", verified=True),
             row("total-order/Snake/p3.hddl", "timeout", planner="panda"),
             row("partial-order/UM-Translog/p1.hddl", "error", planner="panda"),
             row("partial-order/UM-Translog/p2.hddl", "missing", planner="panda")]
    a, b = tmp_path / "ours.json", tmp_path / "panda.json"
    bench.write_rows(a, ours, [{"clock": "cpu", "timeout": 60.0}])
    bench.write_rows(b, panda, [{"clock": "cpu", "timeout": 60.0, "planner": "panda"}])
    assert bench.main(["--compare", str(a), str(b)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert "| total-order | Snake | 3 | 1 | 2 | 1 | 0 | 1 | 1 | 0 |" in lines
    assert "| partial-order | UM-Translog | 1 | 1 | 0 | 0 | 1 | 0 | 0 | 0 |" in lines
    assert lines[-1] == ("| **both** | **all** | **4** | **2** | **2** | **1** | **1** | **1** "
                         "| **1** | **0** |")
    assert "different limits" not in captured.err
    # the PANDA column of a run of both planners counts too; other limits are named
    both = [row("total-order/Snake/p1.hddl", "solved", verified=True, panda_status="timeout")]
    c = tmp_path / "both.json"
    bench.write_rows(c, both, [{"clock": "wall", "timeout": 60.0}])
    assert bench.main(["--compare", str(a), str(c)]) == 0
    captured = capsys.readouterr()
    assert "| total-order | Snake | 1 | 1 | 0 | 0 | 1 | 0 | 3 | 0 |" in captured.out.splitlines()
    assert "different limits" in captured.err
    assert bench.main(["--compare", str(a), str(tmp_path / "absent.json")]) == 2
    assert "absent.json: no such result file" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{not json", encoding="utf-8")
    assert bench.main(["--compare", str(a), str(tmp_path / "bad.json")]) == 2
    assert "--compare: JSONDecodeError" in capsys.readouterr().err
