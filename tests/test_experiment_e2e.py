"""An experiment end to end: learn() over real HTTP (the loopback fake model server), the
real planner and verifier, the reply cache reused when a cell is redone, then the report."""

from __future__ import annotations

import io
import json
import shutil
import sys
from pathlib import Path

import pytest
from budgets import BUDGET

from vision2htn.config import ExperimentConfig
from vision2htn.experiment import LearnStatus, load_cell_results, run_experiment
from vision2htn.report import write_report

sys.path.insert(0, str(Path(__file__).parent))

from fake_llm_server import FakeLLMServer, text

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"


@pytest.mark.slow
def test_experiment_over_http_with_the_real_planner(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))  # no stray cache outside the run folder
    problems = tmp_path / "problems" / "basic"
    problems.mkdir(parents=True)
    for n in ("tower-of-three", "unstack-all"):
        shutil.copy(BW / "problems" / "basic" / f"{n}.pddl", problems)
    good = (BW / "domain.hddl").read_text()
    with FakeLLMServer(default=text(good, usage=(1000, 400))) as srv:
        cfg = ExperimentConfig.model_validate({
            "name": "e2e", "repetitions": 2,
            "domains": [{"name": "bw", "domain": str(BW / "domain.pddl"),
                         "tasks": str(BW / "tasks.pddl"),
                         "problems": str(tmp_path / "problems")}],
            "factors": {"models": [{"spec": f"local:fake@{srv.base_url()}", "label": "fake"}],
                        "visual": ["none"], "tasks": [True], "shots": ["one-shot"]},
            "evaluation": {"timeout": 0, "max_nodes": BUDGET, "jobs": 2},
            "concurrency": {"cells": 2, "model_calls": 1},
        })
        run = tmp_path / "run"
        err = io.StringIO()
        s = run_experiment(cfg, run, stream=err)
        assert (s.done, s.failed) == (2, 0), s.failures
        assert len(srv.requests) == 2  # one learn call per cell, each valid at once
        assert s.input_tokens == 2000 and s.output_tokens == 800
        results = load_cell_results(run)
        for r in results:
            assert r.learn.status is LearnStatus.VALID and r.learn.requests_sent == 1
            assert r.evaluation is not None and r.evaluation.success == {"basic": 1.0}
            assert (run / "cells" / r.cell.id / "learn" / "run.json").is_file()
        # the two repetitions used separate caches (independent samples)
        assert sorted(p.name for p in run.glob("cache-r*.sqlite")) == ["cache-r1.sqlite",
                                                                       "cache-r2.sqlite"]
        # a cell that did not finish (its result lost) runs again from the cached reply
        (run / "cells" / results[0].cell.id / "result.json").unlink()
        s2 = run_experiment(cfg, run, stream=io.StringIO())
        assert (s2.ran, s2.skipped, s2.done) == (1, 1, 2)
        assert len(srv.requests) == 2  # no new request
        redone = next(r for r in load_cell_results(run) if r.cell.id == results[0].cell.id)
        assert redone.learn.requests_sent == 0 and redone.evaluation == results[0].evaluation
    assert "cells 2/2 done" in err.getvalue()
    files = write_report(run)
    assert "2 of 2 cells finished" in files.markdown.read_text()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["done"] == 2 and manifest["input_tokens"] == 2000


@pytest.mark.slow
def test_cli_survives_kill_9_with_the_real_stack(tmp_path: Path) -> None:
    """``vision2htn experiment`` in a subprocess (learn over HTTP, the real planner), killed with
    SIGKILL at random instants mid-run, then completed: no finished cell is lost, changed or
    finished twice, and replies already cached are not requested again."""
    import os
    import random
    import signal
    import subprocess

    sys.path.insert(0, str(Path(__file__).parent / "fixtures" / "experiment"))
    from killing import kill_mid_run

    problems = tmp_path / "problems" / "basic"
    problems.mkdir(parents=True)
    shutil.copy(BW / "problems" / "basic" / "unstack-all.pddl", problems)
    good = (BW / "domain.hddl").read_text()
    with FakeLLMServer(default=text(good, delay=0.3)) as srv:
        cfg = tmp_path / "exp.toml"
        cfg.write_text(f"""
name = "kill"
repetitions = 3
[factors]
models = [{{ spec = "local:fake@{srv.base_url()}", label = "fake" }}]
visual = ["none"]
tasks = [true]
shots = ["one-shot", "few-shot"]
[[domains]]
name = "bw"
domain = "{BW / 'domain.pddl'}"
tasks = "{BW / 'tasks.pddl'}"
problems = "{tmp_path / 'problems'}"
[concurrency]
cells = 2
[evaluation]
timeout = 0
max_nodes = {BUDGET}
jobs = 1
""")
        run = tmp_path / "run"
        env = {**os.environ, "HOME": str(tmp_path)}
        rng = random.Random(3)
        kills = 0
        seen: dict[str, bytes] = {}
        # three runs killed at random instants mid-run, then one allowed to finish
        for attempt in range(4):
            proc = subprocess.Popen([sys.executable, "-m", "vision2htn", "experiment", str(cfg),
                                     "-o", str(run), "-q"], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE)
            if attempt < 3:
                kills += kill_mid_run(proc, run, rng, 6)
            try:
                out, err = proc.communicate(timeout=300)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
                pytest.fail(f"the run did not finish: {err.decode()[-3000:]}")
            now = {p.parent.name: p.read_bytes() for p in run.glob("cells/*/result.json")}
            assert all(now.get(k) == v for k, v in seen.items())
            seen = now
            if proc.returncode == 0:
                assert b"6/6 cells done" in out
                break
            assert proc.returncode == -signal.SIGKILL, err.decode()
        else:
            pytest.fail("the experiment never completed")
    assert kills >= 1 and len(seen) == 6
    # at most one request per cell, plus one per kill (a reply in flight when killed)
    assert 6 <= len(srv.requests) <= 6 + kills
    events = [json.loads(x) for x in (run / "events.jsonl").read_text().splitlines()
              if x.strip().endswith("}")]
    done = [e["cell"] for e in events if e["event"] == "done"]
    assert len(done) == len(set(done))
