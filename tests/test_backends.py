"""External tools: the runner, inputs given as ASTs, timeouts and missing tools.  The mappings of
what the tools print are tested on their recorded output in ``test_backends_replay.py``."""

from __future__ import annotations

import os
import shutil
import stat
import sys
import textwrap
from pathlib import Path

import pytest

import hddl
from hddl.backends import hddl_parser, panda
from hddl.backends.process import RunStatus, find_tool, run
from hddl.planner.result import PlanStatus

DOMAIN = """(define (domain transport)
  (:requirements :typing :hierarchy)
  (:types loc)
  (:predicates (road ?a ?b - loc) (at ?l - loc))
  (:task deliver :parameters (?l - loc))
  (:method m-drive
    :parameters (?a ?b - loc)
    :task (deliver ?b)
    :ordered-subtasks (and (drive ?a ?b)))
  (:action drive
    :parameters (?a ?b - loc)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (not (at ?a)) (at ?b)))
)
"""

PROBLEM = """(define (problem p) (:domain transport)
  (:objects x y - loc)
  (:htn :ordered-subtasks (and (deliver y)))
  (:init (at x) (road x y)))
"""


def stand_in(tmp_path: Path, name: str, body: str) -> Path:
    """An executable Python script (with a shebang) in tmp_path."""
    p = tmp_path / "bin" / name
    p.parent.mkdir(exist_ok=True)
    p.write_text(f"#!{sys.executable}\n" + textwrap.dedent(body))
    p.chmod(p.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return p


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    d, p = tmp_path / "domain.hddl", tmp_path / "problem.hddl"
    d.write_text(DOMAIN)
    p.write_text(PROBLEM)
    return d, p


def _parser(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, output: str, code: int, stream: str = "stdout") -> Path:
    log = tmp_path / "cwd.txt"
    exe = stand_in(
        tmp_path,
        "pandaPIparser",
        f"""
        import os, sys
        open({str(log)!r}, "w").write(os.getcwd())
        args = [a for a in sys.argv[1:] if a != "-C"]
        open(args[2], "w").write("partial output")  # PANDA leaves a partial file even on failure
        sys.{stream}.write({output!r})
        sys.exit({code})
        """,
    )
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(exe))
    return log


# ------------------------------------------------------------------------ pandaPIparser


def test_panda_clean_run_and_domain_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    _parser(tmp_path, monkeypatch, "", 0)
    assert len(panda.check(files[0], files[1])) == 0
    assert len(panda.check(DOMAIN)) == 0  # text, with a generated minimal problem


def test_panda_silent_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    _parser(tmp_path, monkeypatch, "", 3)
    [d] = panda.check(files[0], files[1]).diagnostics
    assert d.code == "H950" and "exit status 3" in d.message


def test_panda_timeout_and_missing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    exe = stand_in(tmp_path, "slow", "import time\ntime.sleep(30)\n")
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(exe))
    [d] = panda.check(files[0], files[1], timeout=0.5).diagnostics
    assert d.code == "H960" and "0.5 s" in d.message
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(tmp_path / "nowhere"))
    [d] = panda.check(files[0], files[1]).diagnostics
    assert d.code == "H961"


def test_panda_ast_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = tmp_path / "seen.txt"
    exe = stand_in(
        tmp_path,
        "pandaPIparser",
        f"""
        import sys
        args = [a for a in sys.argv[1:] if a != "-C"]
        open({str(seen)!r}, "w").write(open(args[0]).read())
        """,
    )
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(exe))
    dom = hddl.parse_domain(DOMAIN)
    assert len(panda.check(dom, hddl.parse_problem(PROBLEM))) == 0
    assert hddl.parse_domain(seen.read_text()) == dom  # written with hddl.dumps


# ------------------------------------------------------------------------ hddl_analyzer


def _analyzer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, stdout: str, stderr: str) -> None:
    exe = stand_in(
        tmp_path,
        "hddl_analyzer",
        f"""
        import sys
        assert sys.argv[1] == "verify"
        sys.stdout.write({stdout!r})
        sys.stderr.write({stderr!r})
        sys.exit(0)  # it always exits 0
        """,
    )
    monkeypatch.setenv("HDDL_ANALYZER", str(exe))


def test_analyzer_ok_and_garbage(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    _analyzer(tmp_path, monkeypatch, "[Ok]\n", "")
    assert len(hddl_parser.check(files[0])) == 0
    _analyzer(tmp_path, monkeypatch, "Segmentation fault\n", "")
    assert hddl_parser.check(files[0]).codes() == ["H960"]
    monkeypatch.setenv("HDDL_ANALYZER", str(tmp_path / "missing"))
    assert hddl_parser.check(files[0]).codes() == ["H961"]


# ------------------------------------------------------------------------ the planning chain

PLAN_OUT = """==>
0 drive x y
root 1
1 deliver y -> m-drive 0
"""


def _chain(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, engine_status: str, *, grounder: str = "ok") -> None:
    parser = stand_in(
        tmp_path,
        "pandaPIparser",
        f"""
        import sys
        if sys.argv[1] == "-c":
            assert "Status: Solved" in open(sys.argv[2]).read()
            open(sys.argv[3], "w").write({PLAN_OUT!r})  # no closing <==, as PANDA writes it
        else:
            open(sys.argv[3], "w").write("htn model")
        """,
    )
    grounder_body = {
        "ok": 'open(sys.argv[2], "w").write("sas model")',
        "unreachable": 'sys.stderr.write("Goal is unreachable ...\\n")',
    }[grounder]
    grounder_exe = stand_in(tmp_path, "pandaPIgrounder", f"import sys\nassert open(sys.argv[1]).read() == 'htn model'\n{grounder_body}\n")
    engine = stand_in(
        tmp_path,
        "pandaPIengine",
        f"""
        import sys
        assert sys.argv[1:5] == ["-g", "none", "-H", "rc2(ff)"] and sys.argv[5] == "-t" and int(sys.argv[6]) >= 1
        print("Search Results")
        print("- Generated 42 search nodes")
        print("- Status: {engine_status}")
        if "{engine_status}" == "Solved":
            print("- Found solution of length 1")
            print({PLAN_OUT!r} + "<==")
        """,
    )
    monkeypatch.setenv("HDDL_PANDA_PARSER", str(parser))
    monkeypatch.setenv("HDDL_PANDA_GROUNDER", str(grounder_exe))
    monkeypatch.setenv("HDDL_PANDA_ENGINE", str(engine))


def test_plan_ast_input_and_missing_tools(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _chain(tmp_path, monkeypatch, "Solved")
    r = panda.plan(hddl.parse_domain(DOMAIN), hddl.parse_problem(PROBLEM))
    assert r.status is PlanStatus.SOLVED
    monkeypatch.setenv("HDDL_PANDA_ENGINE", str(tmp_path / "missing"))
    r = panda.plan(DOMAIN, PROBLEM)
    assert r.status is PlanStatus.ERROR and "pandaPIengine" in r.message


def test_plan_overall_deadline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    _chain(tmp_path, monkeypatch, "Solved")
    slow = stand_in(tmp_path, "slowground", "import time\ntime.sleep(300)\n")
    monkeypatch.setenv("HDDL_PANDA_GROUNDER", str(slow))
    r = panda.plan(files[0], files[1], timeout=1)
    # stopped at the deadline, not when the grounder ends: a margin no load comes near
    assert r.status is PlanStatus.TIMEOUT and r.stats.time_total < 150


def test_plan_cpu_clock_limits_the_chains_cpu_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, files: tuple[Path, Path]) -> None:
    _chain(tmp_path, monkeypatch, "Solved")
    r = panda.plan(files[0], files[1], timeout=60, clock="cpu")
    # every tool's CPU time is added up, on either clock
    assert r.status is PlanStatus.SOLVED and r.stats.extra["clock"] == "cpu"
    assert 0 < r.stats.extra["cpu_seconds"] < 60
    # a grounder that computes past the CPU limit is stopped by it: a timeout, not a crash
    busy = stand_in(tmp_path, "busyground", "while True:\n    pass\n")
    monkeypatch.setenv("HDDL_PANDA_GROUNDER", str(busy))
    r = panda.plan(files[0], files[1], timeout=1, clock="cpu")
    assert r.status is PlanStatus.TIMEOUT, r.message
    # (the kernel's count for the limit and the exit's rusage differ by a tick or two)
    assert "pandaPIgrounder used up the CPU time" in r.message and r.stats.extra["cpu_seconds"] > 0.5
    with pytest.raises(ValueError, match="clock"):
        panda.plan(files[0], files[1], clock="gpu")


# ------------------------------------------------------------------------ the runner


def test_runner_kills_the_process_group(tmp_path: Path) -> None:
    r = run([sys.executable, "-c", "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); time.sleep(60)"], timeout=0.5)
    assert r.status is RunStatus.TIMEOUT
    r = run([str(tmp_path / "no-such-tool")], timeout=5)
    assert r.status is RunStatus.NOT_STARTED and "no-such-tool" in r.error


def test_runner_measures_and_limits_cpu_time() -> None:
    r = run([sys.executable, "-c", "print(sum(range(10**6)))"], timeout=60)
    assert r.status is RunStatus.OK and r.cpu_seconds is not None and r.cpu_seconds > 0
    assert not r.cpu_exceeded
    # RLIMIT_CPU in the child: SIGXCPU after one CPU second, whatever the wall clock says
    r = run([sys.executable, "-c", "while True: pass"], timeout=120, cpu_limit=0.5)
    assert r.status is RunStatus.OK and r.cpu_exceeded and r.cpu_seconds is not None and r.cpu_seconds > 0.5


def test_runner_survives_a_child_reaped_elsewhere(monkeypatch: pytest.MonkeyPatch) -> None:
    """A SIGCHLD handler of the embedding program may reap the child first: the run still
    returns its output, with no CPU time, and no traceback."""
    def reaped_elsewhere(pid: int, options: int) -> tuple[int, int, object]:
        os.waitpid(pid, 0)  # what the other handler did
        raise ChildProcessError(10, "No child processes")

    monkeypatch.setattr(os, "wait4", reaped_elsewhere)  # the module's os is this one
    r = run([sys.executable, "-c", "print('out')"], timeout=60)
    assert r.status is RunStatus.OK and r.stdout.strip() == "out" and r.cpu_seconds is None


def test_find_tool_prefers_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    exe = stand_in(tmp_path, "mytool", "print(1)\n")
    monkeypatch.setenv("HDDL_TEST_TOOL", str(exe))
    assert find_tool("HDDL_TEST_TOOL", "definitely-not-on-path") == str(exe)
    monkeypatch.delenv("HDDL_TEST_TOOL")
    assert find_tool("HDDL_TEST_TOOL", "definitely-not-on-path") is None


# ------------------------------------------------------------------------ live tools

_LIVE_PANDA = bool(shutil.which("pandaPIparser")) and not os.environ.get("HDDL_PANDA_PARSER")
_LIVE_ANALYZER = bool(shutil.which("hddl_analyzer")) and not os.environ.get("HDDL_ANALYZER")


@pytest.mark.live
@pytest.mark.skipif(not _LIVE_PANDA, reason="pandaPIparser is not installed on this machine (not on PATH)")
def test_live_panda(files: tuple[Path, Path]) -> None:
    assert panda.check(files[0], files[1]).ok
    broken = files[0].parent / "broken.hddl"
    broken.write_text(DOMAIN.replace(":task (deliver ?b)", ":task (fly ?b)"))
    assert not panda.check(broken, files[1]).ok


@pytest.mark.live
@pytest.mark.skipif(not (_LIVE_PANDA and shutil.which("pandaPIgrounder") and shutil.which("pandaPIengine")), reason="the PANDA chain (pandaPIparser, pandaPIgrounder, pandaPIengine) is not installed on this machine")
def test_live_panda_plan(files: tuple[Path, Path]) -> None:
    r = panda.plan(files[0], files[1], timeout=300)
    assert r.status is PlanStatus.SOLVED and r.plan is not None
    assert hddl.verify(hddl.parse_domain(DOMAIN), hddl.parse_problem(PROBLEM), r.plan).ok


@pytest.mark.live
@pytest.mark.skipif(not _LIVE_ANALYZER, reason="hddl_analyzer (HDDL-Parser) is not installed on this machine (not on PATH)")
def test_live_analyzer(files: tuple[Path, Path]) -> None:
    assert hddl_parser.check(files[0], files[1]).ok
