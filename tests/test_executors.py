"""Where units of work run: the local process pool and a Dask LocalCluster on loopback give the
same guarantees (hard limits, one rerun of a lost unit, each unit reported once), and
evaluate-dir gives the same results on both, resuming from each other's journals."""

from __future__ import annotations

import itertools
import os
import re
import signal
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from budgets import BUDGET

from vision2htn.executors import (
    Executor,
    ExecutorError,
    Outcome,
    OutcomeKind,
    Unit,
    get_executor,
)
from vision2htn.executors.local import LocalExecutor

FIX = Path(__file__).parent / "fixtures" / "evaluate"


@pytest.fixture(scope="module")
def workers_module() -> Any:
    mp = pytest.MonkeyPatch()
    mp.syspath_prepend(str(FIX))
    import workers

    yield workers
    mp.undo()


@pytest.fixture(scope="module")
def dask_executor(workers_module: Any) -> Any:
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    from vision2htn.executors.dask import DaskExecutor

    ex = DaskExecutor(workers=2)
    yield ex
    ex.close()


def _run(ex: Executor, fn: Any, units: list[Unit[Any]]) -> dict[int, Outcome[Any]]:
    got: dict[int, Outcome[Any]] = {}
    caller = threading.get_ident()

    def on(u: Unit[Any], o: Outcome[Any]) -> None:
        assert threading.get_ident() == caller  # reported on the calling thread
        assert u.index not in got  # exactly once
        got[u.index] = o

    ex.run(fn, units, on)
    assert sorted(got) == sorted(u.index for u in units)
    return got


def _outcomes_of_every_kind(ex: Executor, workers: Any, tmp_path: Path) -> None:
    # generous limits where nothing should be stopped: a fresh worker's first unit also
    # imports the code, which takes seconds on a loaded machine
    actions = ["ok", "raise", "die", "ok"]
    units = [Unit(i, (a, str(tmp_path)), 300.0) for i, a in enumerate(actions)]
    got = _run(ex, workers.unit, units)
    assert got[0].kind is OutcomeKind.DONE and str(got[0].value).startswith("ok in")
    assert got[1].kind is OutcomeKind.FAILED and "ValueError: bad unit" in got[1].message
    assert got[2].kind is OutcomeKind.LOST and "died" in got[2].message
    assert got[3].kind is OutcomeKind.DONE
    # the dying unit ran exactly twice (one rerun); the failing one once
    assert len(list(tmp_path.glob("runs-die-*"))) == 2
    assert len(list(tmp_path.glob("runs-raise-*"))) == 1
    # a unit past its hard limit is stopped, and the executor goes on
    got = _run(ex, workers.unit, [Unit(0, ("hang", str(tmp_path)), 5.0),
                                  Unit(1, ("ok", str(tmp_path)), 300.0)])
    assert got[0].kind is OutcomeKind.OVERDUE and got[0].seconds >= 5.0
    assert got[1].kind is OutcomeKind.DONE
    got = _run(ex, workers.unit, [Unit(0, ("ok", str(tmp_path)), 300.0)])
    assert got[0].kind is OutcomeKind.DONE


def _survives_a_killed_worker(ex: Executor, workers: Any, tmp_path: Path) -> None:
    def killer() -> None:
        pid_file = tmp_path / "pid"
        for _ in range(1200):  # a step budget, not a verdict: the unit waits 120 s for us
            if pid_file.exists():
                os.kill(int(pid_file.read_text()), signal.SIGKILL)
                return
            time.sleep(0.05)

    t = threading.Thread(target=killer)
    t.start()
    got = _run(ex, workers.unit, [Unit(0, ("victim", str(tmp_path)), 300.0),
                                  Unit(1, ("ok", str(tmp_path)), 300.0)])
    t.join()
    assert got[0].kind is OutcomeKind.DONE and str(got[0].value).startswith("victim in")
    assert got[1].kind is OutcomeKind.DONE
    runs = sorted(tmp_path.glob("runs-victim-*"))
    assert len(runs) == 2 and runs[0].read_text() != runs[1].read_text()  # another process


def test_local_outcomes(workers_module: Any, tmp_path: Path) -> None:
    _outcomes_of_every_kind(LocalExecutor(workers=2), workers_module, tmp_path)


def test_local_survives_a_killed_worker(workers_module: Any, tmp_path: Path) -> None:
    _survives_a_killed_worker(LocalExecutor(workers=2), workers_module, tmp_path)


def test_dask_outcomes(dask_executor: Any, workers_module: Any, tmp_path: Path) -> None:
    _outcomes_of_every_kind(dask_executor, workers_module, tmp_path)


def test_dask_survives_a_killed_worker(dask_executor: Any, workers_module: Any,
                                       tmp_path: Path) -> None:
    _survives_a_killed_worker(dask_executor, workers_module, tmp_path)


def test_get_executor() -> None:
    assert get_executor(None, workers=3).describe() == "local: 3 process(es)"
    ex = LocalExecutor(workers=1)
    assert get_executor(ex) is ex
    with pytest.raises(ExecutorError, match="unknown executor 'slurm'"):
        get_executor("slurm")
    with pytest.raises(ExecutorError, match="for the dask executor"):
        get_executor("local", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ExecutorError, match="at least 1"):
        LocalExecutor(workers=0)


def test_bad_scheduler_addresses_are_rejected_before_connecting() -> None:
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    from vision2htn.executors.dask import _check_address

    for bad in ("http://[::1", "tcp://", "tcp://host", "ftp://host:1", "tcp://h:notaport"):
        with pytest.raises(ExecutorError):
            _check_address(bad)
    assert _check_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"


def _study_sets(corpora: Path) -> tuple[Path, dict[str, Any], dict[str, Path]]:
    v = corpora / "vision2htn"
    pf = v / "planning_files"
    # the basic sets: every sample domain, quick verdicts of every kind
    problems = {d: {"basic": pf / d / "pddl_problems" / "basic"} for d in ("blocksworld",
                                                                          "overcooked")}
    tasks = {d: pf / d / f"{d}_predefined_tasks.pddl" for d in ("blocksworld", "overcooked")}
    return v / "outputs-sample", problems, tasks


def _verdicts(res: Any) -> list[tuple[str, str, str]]:
    # the verdicts, not the plans: the planner's portfolio may answer with another member's
    # plan when two finish at once (docs/planner.md), wherever it runs
    return [(Path(e.file).name, r.name, r.status.value)
            for e in res.entries for r in e.evaluation.results]


def test_evaluate_dir_on_dask_equals_local_and_resumes_across(
        dask_executor: Any, corpora: Path, tmp_path: Path) -> None:
    from vision2htn.evaluation import evaluate_dir, read_jsonl

    folder, problems, tasks = _study_sets(corpora)
    local = evaluate_dir(folder, problems, tasks=tasks, jobs=2, timeout=None, max_nodes=BUDGET,
                         out=tmp_path / "local")
    on_dask = evaluate_dir(folder, problems, tasks=tasks, timeout=None, max_nodes=BUDGET, executor=dask_executor,
                           out=tmp_path / "dask")
    assert _verdicts(on_dask) == _verdicts(local)
    assert {s for *_, s in _verdicts(local)} >= {"solved", "unsolvable", "invalid-domain"}
    # journals and observations: the same lines in the same order, up to the clocks
    for e in local.entries:
        name = Path(e.file).stem
        a = read_jsonl(tmp_path / "local" / "journal" / f"{name}.jsonl")
        b = read_jsonl(tmp_path / "dask" / "journal" / f"{name}.jsonl")
        clocks = ("time", "wall", "stats", "plan_length", "message", "plan")
        assert [{k: v for k, v in r.items() if k not in clocks} for r in a] == [
            {k: v for k, v in r.items() if k not in clocks} for r in b]
    assert (tmp_path / "local" / "observations.json").read_text() == (
        tmp_path / "dask" / "observations.json").read_text()
    # an interrupted local run (half of each journal kept) resumes on the cluster, and an
    # interrupted cluster run resumes locally: only the missing problems are planned
    for src, executor in (("local", dask_executor), ("dask", "local")):
        for j in (tmp_path / src / "journal").glob("*.jsonl"):
            lines = j.read_text().splitlines(keepends=True)
            j.write_text("".join(lines[: len(lines) // 2]))
        kept = sum(len(read_jsonl(j)) for j in (tmp_path / src / "journal").glob("*.jsonl"))
        planned: list[str] = []
        again = evaluate_dir(folder, problems, tasks=tasks, jobs=2, timeout=None, max_nodes=BUDGET,
                             executor=executor, out=tmp_path / src,
                             on_result=lambda f, r, seen=planned: seen.append(r.name))
        assert _verdicts(again) == _verdicts(local)
        assert len(planned) == len(_verdicts(local)) - kept


def test_cli_evaluate_dir_with_the_dask_executor(corpora: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed", reason="the dask extra is not installed")
    from vision2htn.cli import main

    v = corpora / "vision2htn"
    folder = tmp_path / "outputs"
    folder.mkdir()
    name = "blocksworld_intermediate_gemini_withTask_noExample.hddl"
    (folder / name).write_bytes((v / "outputs-sample" / name).read_bytes())
    rc = main(["evaluate-dir", str(folder), "--problems",
               f"blocksworld={v / 'planning_files' / 'blocksworld' / 'pddl_problems'}",
               "--executor", "dask", "--jobs", "2", "--quiet", "--timeout", "0", "--max-nodes", str(BUDGET)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert name in out and "6/6" in out


def _grid(tmp_path: Path, base_url: str, repetitions: int, **concurrency: Any) -> Any:
    import shutil

    from vision2htn.config import ExperimentConfig

    root = Path(__file__).resolve().parent.parent / "examples" / "blocksworld"
    problems = tmp_path / "problems" / "basic"
    problems.mkdir(parents=True, exist_ok=True)
    for n in ("tower-of-three", "unstack-all"):
        shutil.copy(root / "problems" / "basic" / f"{n}.pddl", problems)
    return ExperimentConfig.model_validate({
        "name": "grid", "repetitions": repetitions,
        "domains": [{"name": "bw", "domain": str(root / "domain.pddl"),
                     "tasks": str(root / "tasks.pddl"), "problems": str(tmp_path / "problems")}],
        "factors": {"models": [{"spec": f"local:fake@{base_url}", "label": "fake"}],
                    "visual": ["none"], "tasks": [True], "shots": ["one-shot"]},
        "evaluation": {"timeout": 0, "max_nodes": BUDGET, "jobs": 1},
        "concurrency": {"cells": 2, **concurrency},
    })


def test_experiment_on_dask_equals_local_and_holds_the_rate_limit(
        dask_executor: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Cells as units on a LocalCluster: learn over HTTP from the workers (the loopback fake
    server), evaluate in the worker; the same observations as threads here; the requests of
    all workers together keep the grid's rate (the slots its limiter grants, journalled);
    a rerun on either executor sends no request (the reply caches are shared)."""
    import io
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from fake_llm_server import FakeLLMServer, text

    from vision2htn.experiment import load_cell_results, run_experiment

    monkeypatch.setenv("HOME", str(tmp_path))
    # the slots the cluster's limiter grants, journalled by the workers: the rate is checked on
    # them, not on arrival times (a loaded machine delays a request after its slot, which
    # shortens the next gap at the server without any fault of the limiter)
    from vision2htn import ratelimit

    journal = tmp_path / "slots.tsv"
    init = ratelimit.DaskRateLimit.__init__

    def journalled(self: Any, *args: Any, **kw: Any) -> None:
        init(self, *args, **kw)
        self.journal = str(journal)

    monkeypatch.setattr(ratelimit.DaskRateLimit, "__init__", journalled)
    good = (Path(__file__).resolve().parent.parent / "examples" / "blocksworld" /
            "domain.hddl").read_text()
    arrivals: list[float] = []
    with FakeLLMServer(default=text(good, usage=(1000, 400))) as srv:
        srv.on_request = lambda rec: arrivals.append(time.monotonic())
        cfg = _grid(tmp_path, srv.base_url(), 4, requests_per_minute={"local": 120})
        local = run_experiment(cfg, tmp_path / "local", stream=io.StringIO())
        assert (local.done, local.failed) == (4, 0), local.failures
        err = io.StringIO()
        arrivals.clear()
        on_dask = run_experiment(cfg, tmp_path / "dask", stream=err, executor=dask_executor)
        assert (on_dask.done, on_dask.failed) == (4, 0), on_dask.failures
        # (a worker of the module's cluster may be restarting after the kill tests)
        assert re.search(r"cells on dask: LocalCluster of [12] worker\(s\) at tcp://127\.0\.0\.1:",
                         err.getvalue()), err.getvalue()
        assert len(arrivals) == 4
        slots = [float(line.split("\t")[1]) for line in journal.read_text().splitlines()]
        assert len(slots) == 4 and all(line.startswith("local\t")
                                       for line in journal.read_text().splitlines())
        gaps = [b - a for a, b in itertools.pairwise(slots)]
        assert min(gaps) >= 0.5 - 1e-6, gaps  # 120 requests per minute: slots 0.5 s apart
        assert (tmp_path / "local" / "observations.json").read_text() == (
            tmp_path / "dask" / "observations.json").read_text()
        assert [r.evaluation for r in load_cell_results(tmp_path / "local")] == [
            r.evaluation for r in load_cell_results(tmp_path / "dask")]
        # an interrupted cluster run resumes here, from the replies the workers cached
        sent = len(srv.requests)
        first = load_cell_results(tmp_path / "dask")[0].cell.id
        (tmp_path / "dask" / "cells" / first / "result.json").unlink()
        again = run_experiment(cfg, tmp_path / "dask", stream=io.StringIO())
        assert (again.ran, again.skipped) == (1, 3) and len(srv.requests) == sent


def test_experiment_refuses_workers_that_cannot_see_the_run_folder(
        dask_executor: Any, tmp_path: Path) -> None:
    from vision2htn.experiment import ExperimentError, ExperimentRunner

    cfg = _grid(tmp_path, "http://127.0.0.1:9/v1", 1)
    runner = ExperimentRunner(cfg, tmp_path / "run", executor=dask_executor)
    # the workers see this machine's files; a folder that exists only "here" is simulated by
    # removing it between the client's creation of it and the check
    original = runner._run_on_cluster

    def vanish(*args: Any, **kw: Any) -> Any:
        import shutil

        shutil.rmtree(tmp_path / "run")
        return original(*args, **kw)

    runner._run_on_cluster = vanish  # type: ignore[method-assign]
    with pytest.raises(ExperimentError, match="cannot see the run folder"):
        runner.run()


def test_rate_limit_spaces_threads() -> None:
    from vision2htn.ratelimit import RateLimit

    t = [0.0]
    waits: list[float] = []

    def sleep(s: float) -> None:
        waits.append(s)

    limit = RateLimit({"OpenAI": 30}, sleep=sleep, now=lambda: t[0])
    for _ in range(3):
        limit("openai")
    assert waits == [2.0, 4.0]  # 30 per minute: slots 0, 2, 4 s
    t[0] = 100.0  # after a pause nothing is owed
    limit("openai")
    assert waits == [2.0, 4.0]
    limit("gemini")  # no rate: never waits
    assert waits == [2.0, 4.0]


def test_evaluate_dir_shows_a_progress_bar_on_a_terminal(corpora: Path, tmp_path: Path) -> None:
    """On a terminal the problems done and the time left show as a tqdm bar; in a pipe, one
    line per problem (what logs want)."""
    import pty
    import subprocess
    import sys

    v = corpora / "vision2htn"
    folder = tmp_path / "outputs"
    folder.mkdir()
    name = "blocksworld_intermediate_gemini_withTask_noExample.hddl"
    (folder / name).write_bytes((v / "outputs-sample" / name).read_bytes())
    argv = [sys.executable, "-m", "vision2htn", "evaluate-dir", str(folder), "--problems",
            f"blocksworld={v / 'planning_files' / 'blocksworld' / 'pddl_problems'}",
            "--jobs", "1", "--timeout", "0", "--max-nodes", str(BUDGET)]
    main_fd, sub_fd = pty.openpty()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=sub_fd, stdin=subprocess.DEVNULL)
    os.close(sub_fd)
    chunks: list[bytes] = []
    while True:
        try:
            data = os.read(main_fd, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    assert proc.wait(timeout=300) == 0
    os.close(main_fd)
    tty = b"".join(chunks).decode(errors="replace")
    assert "planning: 100%" in tty and "17/17" in tty and "problem/s" in tty
    piped = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert piped.returncode == 0
    assert "planning:" not in piped.stderr
    assert len([ln for ln in piped.stderr.splitlines() if ln.startswith("[")]) == 17
