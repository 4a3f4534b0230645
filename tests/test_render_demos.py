"""The committed Blocksworld demonstrations, and the ``render`` / ``demos`` commands."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import hddl
from vision2htn.cli import main
from vision2htn.frames import load_frames
from vision2htn.render import World, load_trace, simulate
from vision2htn.render.demos import DEFAULT_COUNTS, DemoIndex, choose_problems

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = ROOT / "examples" / "blocksworld"
DEMOS = BLOCKS / "demos"
FIX = Path(__file__).parent / "fixtures" / "render"
TRACES = sorted(DEMOS.glob("*/*/trace.json"))
REGENERATE = "regenerate them with: vision2htn demos examples/blocksworld"


def test_blocksworld_demos_cover_every_level() -> None:
    expected = choose_problems(BLOCKS, DEFAULT_COUNTS)
    have = {(t.parent.parent.name, t.parent.name) for t in TRACES}
    assert have == {(level, p.stem) for level, p in expected}, REGENERATE
    index = DemoIndex.model_validate_json((DEMOS / "index.json").read_text())
    assert len(index.demos) == len(expected)
    assert sum(1 for e in index.demos if e.level == "hard") == 2


@pytest.mark.parametrize("trace_file", TRACES, ids=lambda p: f"{p.parent.parent.name}/{p.parent.name}")
def test_committed_demo_keyframes_one_per_state(trace_file: Path) -> None:
    trace = load_trace(trace_file)
    video = trace_file.parent / "demo.mp4"
    # the trace still matches the example: its plan replays to its states
    problem = BLOCKS / "problems" / trace_file.parent.parent.name / f"{trace_file.parent.name}.pddl"
    world = World(hddl.parse_domain(BLOCKS / "domain.pddl"), hddl.parse_problem(problem))
    steps = simulate(world, [(s.action, s.args) for s in trace.steps])
    assert world.spell_state(world.initial_state()) == trace.initial_state, REGENERATE
    assert [world.spell_state(s.state) for s in steps] == [s.state for s in trace.steps], REGENERATE
    # and keyframe selection finds exactly one frame per state shown still, inside its segment
    keys = load_frames(video, keyframes=True)
    assert len(keys) == len(trace.still_frames) == len(trace.states())
    for key, (first, last) in zip(keys, trace.still_frames, strict=True):
        assert first <= key.index <= last
    assert keys[-1].index < trace.frame_count


def mini_example(tmp_path: Path) -> Path:
    ex = tmp_path / "mini"
    (ex / "problems" / "basic").mkdir(parents=True)
    for name in ("domain.pddl", "domain.hddl", "tasks.pddl"):
        shutil.copy(BLOCKS / name, ex / name)
    first = sorted((BLOCKS / "problems" / "basic").glob("*.pddl"))[0]
    shutil.copy(first, ex / "problems" / "basic" / first.name)
    return ex


def test_demos_command_renders_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ex = mini_example(tmp_path)
    args = ["demos", str(ex), "--size", "160x100", "--fps", "5", "--hold", "0.6"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "rendered" in out and "1 of 1 demonstrations" in out
    traces = list((ex / "demos").glob("basic/*/trace.json"))
    assert len(traces) == 1 and (traces[0].parent / "demo.mp4").is_file()
    index = json.loads((ex / "demos" / "index.json").read_text())
    assert index["format"] == "vision2htn-demos/1" and index["size"] == [160, 100]
    before = (traces[0].parent / "demo.mp4").stat().st_mtime_ns
    assert main(args) == 0
    assert "unchanged" in capsys.readouterr().out
    assert (traces[0].parent / "demo.mp4").stat().st_mtime_ns == before
    # other settings: rendered again
    assert main([*args[:-2], "--hold", "0.4"]) == 0
    assert "rendered" in capsys.readouterr().out


def test_demos_command_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demos", str(tmp_path / "nope")]) == 2
    assert "no such example folder" in capsys.readouterr().err
    assert main(["demos", str(tmp_path)]) == 2
    assert "domain.pddl is missing" in capsys.readouterr().err


def test_render_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "clip" / "demo.mp4"
    code = main(["render", str(FIX / "blocks-3.pddl"), "--plan", str(FIX / "blocks-3.ipc"),
                 "--domain", str(FIX / "blocks-domain.pddl"), "-o", str(out),
                 "--size", "160x100", "--fps", "5", "--hold", "0.4"])
    assert code == 0, capsys.readouterr().err
    assert "6 actions" in capsys.readouterr().out
    trace = load_trace(out.parent / "trace.json")
    assert len(trace.steps) == 6 and trace.size == (160, 100)


def test_render_command_finds_the_example_domain(tmp_path: Path) -> None:
    problem = next((BLOCKS / "problems" / "basic").glob("*.pddl"))
    plan = tmp_path / "empty.plan"
    plan.write_text("; nothing to do\n")
    assert main(["render", str(problem), "--plan", str(plan), "-o", str(tmp_path / "d.mp4"),
                 "--size", "160x100", "--trace", str(tmp_path / "t.json")]) == 0
    assert load_trace(tmp_path / "t.json").domain == "blocksworld"


def test_render_command_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    problem, plan = str(FIX / "blocks-3.pddl"), str(FIX / "blocks-3.plan")
    domain = ["--domain", str(FIX / "blocks-domain.pddl")]
    assert main(["render", str(tmp_path / "none.pddl"), "--plan", plan]) == 2
    assert "no such problem file" in capsys.readouterr().err
    assert main(["render", problem, "--plan", str(tmp_path / "none.plan"), *domain]) == 2
    assert "no such plan file" in capsys.readouterr().err
    assert main(["render", problem, "--plan", plan, *domain, "-o", str(tmp_path / "x.gif")]) == 2
    assert ".mp4" in capsys.readouterr().err
    bad = tmp_path / "bad.plan"
    bad.write_text("(pick-up a)\n")
    assert main(["render", problem, "--plan", str(bad), *domain, "-o", str(tmp_path / "v.mp4")]) == 1
    assert "precondition not satisfied: (clear a) is false" in capsys.readouterr().err
    lonely = tmp_path / "p.pddl"
    shutil.copy(FIX / "blocks-3.pddl", lonely)
    assert main(["render", str(lonely), "--plan", plan]) == 2
    assert "give --domain" in capsys.readouterr().err
