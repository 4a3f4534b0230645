"""The README's model command and Python snippet exactly as written (against the loopback fake
server), what ``--demos`` accepts, the early exits and ``dir(vision2htn)`` (issue 13, items 1, 8)."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from budgets import BUDGET
from fake_llm_server import FakeLLMServer, text

from vision2htn.cli import main
from vision2htn.demos import DemosError, describe, discover_demos
from vision2htn.learning import LearnError, learn

ROOT = Path(__file__).resolve().parent.parent
BW = ROOT / "examples" / "blocksworld"
GOOD = (BW / "domain.hddl").read_text()
KEY_VARS = ("OPENAI_API_KEY", "ANTHROPIC_API_KEY", "GEMINI_API_KEY", "LOCAL_API_KEY",
            "OPENAI_BASE_URL", "ANTHROPIC_BASE_URL", "GEMINI_BASE_URL", "LOCAL_BASE_URL")


@pytest.fixture
def server() -> Iterator[FakeLLMServer]:
    with FakeLLMServer() as srv:
        yield srv


def _section(heading: str) -> str:
    readme = (ROOT / "README.md").read_text()
    return readme.split(heading, 1)[1].split("\n## ", 1)[0]


def _blocks(section: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", section, re.S)


def _workdir(tmp_path: Path) -> Path:
    """A scratch folder where ``examples/`` is the repository's (commands write ``runs/`` here)."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "examples").symlink_to(ROOT / "examples")
    return work


def _env(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in KEY_VARS}
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["VISION2HTN_CACHE"] = str(tmp_path / "cache.sqlite")
    env.update(extra)
    return env


def test_the_readme_model_command_as_written(server: FakeLLMServer, tmp_path: Path) -> None:
    (block,) = [b for b in re.findall(r"```\n(.*?)```", _section("## Learning a domain with a model"), re.S)
                if "vision2htn learn" in b]
    env = _env(tmp_path)
    lines = []
    for line in block.replace("\\\n", " ").splitlines():
        if line.startswith("export "):
            name = line.split()[1].split("=", 1)[0]
            env[name] = "sk-readme-test-0123456789"  # the README's placeholder, made concrete
        elif line.strip():
            lines.append(line)
    (command,) = lines
    argv = shlex.split(command)
    assert argv[:2] == ["vision2htn", "learn"] and "--demos" in argv
    server.push(text(GOOD))
    work = _workdir(tmp_path)
    # beside the test server, a node budget: the semantic verdict must not depend on the load
    proc = subprocess.run([*argv, "--base-url", server.base_url(), "--semantic-max-nodes", str(BUDGET)],
                          cwd=work, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "7 demonstrations, 40 frames" in proc.stderr
    (req,) = server.requests
    assert req.model == "gpt-5.4" and len(req.images) == 40
    assert req.headers["authorization"] == "Bearer sk-readme-test-0123456789"
    # the captions name the demonstrations, in their folder order
    assert "Demonstration 1 (move-top-block)" in req.text and "Demonstration 7 (unstack-all)" in req.text
    assert (work / "runs" / "bw" / "domain.hddl").is_file()
    # the rendered demonstrations have traces: the semantic stage checks them too
    assert json.loads((work / "runs" / "bw" / "run.json").read_text())["status"] == "consistent"


def test_the_readme_python_snippet_as_written(server: FakeLLMServer, tmp_path: Path) -> None:
    (snippet,) = _blocks(_section("## Learning a domain with a model"), "python")
    assert "vision2htn.learn(" in snippet
    server.push(text(GOOD))
    env = _env(tmp_path, ANTHROPIC_API_KEY="sk-ant-readme-test", ANTHROPIC_BASE_URL=server.base_url("anthropic"))
    proc = subprocess.run([sys.executable, "-c", snippet], cwd=_workdir(tmp_path), env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("consistent ") and "(define (domain blocksworld)" in proc.stdout
    (req,) = server.requests
    assert req.wire == "anthropic" and len(req.images) == 40


# -- what --demos takes --------------------------------------------------------------------------


def test_every_form_of_demos_and_their_order(tmp_path: Path) -> None:
    basic = BW / "demos" / "basic"
    names = ["move-top-block", "reverse-three", "tower-of-four", "tower-of-three", "two-pairs",
             "uncover-and-move", "unstack-all"]
    assert [d.name for d in discover_demos(basic)] == names                     # a folder of demo folders
    assert [d.name for d in discover_demos(basic / "reverse-three")] == ["reverse-three"]  # a demo folder
    one = discover_demos(basic / "reverse-three" / "demo.mp4")                  # a video
    assert one[0].kind == "video" and one[0].trace == basic / "reverse-three" / "trace.json"
    every = discover_demos(BW / "demos")                                         # all levels
    assert len(every) == len(list((BW / "demos").glob("*/*/demo.mp4")))
    assert [d.source.parent.parent.name for d in every][:1] == ["basic"]
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in (10, 2, 1):
        (frames / f"f{i}.png").write_bytes(b"png")
    mixed = discover_demos([frames, basic / "two-pairs"])                       # a frame folder, in order
    assert [(d.name, d.kind) for d in mixed] == [("frames", "frames"), ("two-pairs", "video")]
    assert describe(mixed, frames=9) == "2 demonstrations, 9 frames"
    with pytest.raises(DemosError, match="no such demonstration"):
        discover_demos([tmp_path / "nope"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(DemosError, match="no demonstration in this folder"):
        discover_demos(tmp_path / "empty")
    only_trace = tmp_path / "t"
    only_trace.mkdir()
    (only_trace / "trace.json").write_text("{}")
    assert discover_demos(only_trace)[0].kind == "trace"
    with pytest.raises(DemosError, match="nothing to see"):
        discover_demos(only_trace, frames=True)


def test_natural_order_within_a_folder(tmp_path: Path) -> None:
    for n in (10, 2, 1):
        d = tmp_path / f"demo-{n}"
        d.mkdir()
        (d / "demo.mp4").write_bytes(b"x")
    assert [d.name for d in discover_demos(tmp_path)] == ["demo-1", "demo-2", "demo-10"]


# -- early exits agree -------------------------------------------------------------------------


def test_htn_maker_without_tasks_is_a_usage_error_without_a_run_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    rc = main(["learn", "--domain", str(BW / "domain.pddl"), "--demos", str(BW / "demos" / "basic"),
               "--model", "htn-maker", "-o", str(out), "-q"])
    assert rc == 2 and "needs annotated tasks" in capsys.readouterr().err and not out.exists()


def test_htn_maker_without_demonstrations_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(LearnError, match="at least one demonstration"):
        learn(None, BW / "domain.pddl", tasks=BW / "tasks.pddl", model="htn-maker", out_dir=tmp_path / "a")
    assert not (tmp_path / "a").exists()
    rc = main(["learn", "--domain", str(BW / "domain.pddl"), "--tasks", str(BW / "tasks.pddl"),
               "--model", "htn-maker", "-o", str(tmp_path / "b"), "-q"])
    assert rc == 2 and "at least one demonstration" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_run_with_a_model_and_no_key_leaves_no_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    out = tmp_path / "run"
    rc = main(["run", str(BW), "-o", str(out), "--model", "gemini:gemini-2.5-pro", "-q"])
    assert rc == 2 and "GEMINI_API_KEY is not set" in capsys.readouterr().err
    assert not out.exists()


def test_dir_lists_the_public_api() -> None:
    proc = subprocess.run([sys.executable, "-c", "import vision2htn; print(dir(vision2htn))"],
                          capture_output=True, text=True, timeout=600, check=True)
    names = set(eval(proc.stdout))  # a printed list of strings
    assert {"learn", "evaluate", "run_example", "LearnResult", "LearnStatus", "AttemptStatus",
            "Evaluation", "ProblemStatus", "PipelineResult"} <= names
    assert not names & {"Any", "TYPE_CHECKING", "annotations", "importlib"}


def test_the_main_job_figure_agrees_everywhere() -> None:
    figure = "about 7 s of CPU time"
    readme = " ".join((ROOT / "README.md").read_text().split())
    htn_maker = " ".join((ROOT / "docs" / "htn-maker.md").read_text().split())
    assert figure in readme and figure in htn_maker
    benchmarks = (ROOT / "docs" / "benchmarks.md").read_text()
    assert "**6.8 s**" in benchmarks and "6.8 s" in readme and "6.8 s" in htn_maker
    assert "about 6 seconds" not in readme and "11–15 s" not in htn_maker
