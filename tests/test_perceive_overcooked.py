"""Overcooked perception from pixels: every rendered demonstration read back exactly (states and
actions against trace.json), robust to compression and noise; doubts flagged; the learner's and
the main job's use of it."""

from __future__ import annotations

import json
import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest
from budgets import BUDGET
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from vision2htn.frames import Frame, load_frames
from vision2htn.perceive import (
    ActionStatus,
    CheckStatus,
    FlagKind,
    KitchenScene,
    PerceptionError,
    PerceptionStatus,
    PerceptionWarning,
    check_demos,
    perceive_overcooked,
    read_view,
    traces_for_demos,
)
from vision2htn.render import load_trace, render_frames, render_plan
from vision2htn.render.demos import make_demos
from vision2htn.render.video import VideoSink

ROOT = Path(__file__).resolve().parent.parent
KITCHEN = ROOT / "examples" / "overcooked"
DOMAIN_FILE = KITCHEN / "domain.pddl"
DOMAIN = hddl.parse_domain(DOMAIN_FILE)
# a few demonstrations covering the cases: one cook; small and large onion soups that look
# alike (the domain tells them apart); two cooks at the pot (twin start-cook actions)
FAST = ("basic/onion-soup-one-agent", "basic/two-onion-soups-two-pots", "basic/mixed-soup-two-agents")


def plan_for(problem: Path) -> list[tuple[str, tuple[str, ...]]]:
    ref = hddl.parse_domain(KITCHEN / "domain.hddl")
    goal = hddl.goal_problem(ref, hddl.parse_problem(problem), tasks=hddl.parse_tasks(KITCHEN / "tasks.pddl"))
    result = hddl.plan(ref, goal, timeout=None, max_nodes=BUDGET)
    assert result.solved and result.plan is not None, result.message
    return [(n, tuple(a)) for n, a in result.plan.actions]


def assert_exact(p_states: Sequence[Sequence[str]], p_actions: Sequence[tuple[str, Sequence[str]]],
                 trace_file: Path) -> None:
    truth = load_trace(trace_file)
    assert [list(s) for s in p_states] == truth.states()
    assert [(n, list(a)) for n, a in p_actions] == [(s.action, s.args) for s in truth.steps]


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The FAST demonstrations, rendered at the default size into a temporary folder."""
    out = tmp_path_factory.mktemp("overcooked-demos")
    made = {}
    for name in FAST:
        problem = KITCHEN / "problems" / f"{name}.pddl"
        r = render_plan(DOMAIN_FILE, problem, plan_for(problem), out / name)
        made[name] = r.video.parent
    return made


@pytest.mark.parametrize("name", FAST)
def test_rendered_demo_is_perceived_exactly(demos: dict[str, Path], name: str) -> None:
    demo = demos[name]
    p = perceive_overcooked(demo / "demo.mp4", DOMAIN, KITCHEN / "problems" / f"{name}.pddl")
    assert_exact(p.states, [(a.name, a.args) for a in p.actions], demo / "trace.json")
    assert p.status in (PerceptionStatus.SURE, PerceptionStatus.UNSURE)
    # every keyframe was read; the only doubt the example can raise is a twin action
    assert all(k.atoms is not None for k in p.frames)
    assert {f.kind for f in p.flags} <= {FlagKind.SEVERAL_ACTIONS}


def test_twin_actions_are_flagged_not_hidden(demos: dict[str, Path]) -> None:
    # two cooks stand at the pot when the mixed soup starts cooking: either could have started
    # it, and nothing drawn tells which
    name = "basic/mixed-soup-two-agents"
    p = perceive_overcooked(demos[name] / "demo.mp4", DOMAIN, KITCHEN / "problems" / f"{name}.pddl")
    [flag] = p.flags
    assert flag.kind is FlagKind.SEVERAL_ACTIONS and "start-cook alex" in flag.reason and "start-cook bob" in flag.reason
    twin = p.actions[flag.step or 0]
    assert twin.name == "start-cook" and twin.status is ActionStatus.AMBIGUOUS
    assert p.status is PerceptionStatus.UNSURE and p.to_trace().unsure == (flag.step,)


def test_look_alike_soups_are_told_apart_by_the_domain(demos: dict[str, Path]) -> None:
    name = "basic/two-onion-soups-two-pots"
    problem = KITCHEN / "problems" / f"{name}.pddl"
    p = perceive_overcooked(demos[name] / "demo.mp4", DOMAIN, problem)
    scene = KitchenScene.build(DOMAIN, hddl.parse_problem(problem), (640, 400),
                               problem.read_text(encoding="utf-8"))
    # the small and the large onion soup are drawn alike ...
    assert any({"small-onion-soup", "large-onion-soup"} <= set(lk.items) for lk in scene.looks)
    # ... yet each pot cooks the one its contents make
    cooks = [a.args[3] for a in p.actions if a.name == "start-cook"]
    truth = [s.args[3] for s in load_trace(demos[name] / "trace.json").steps if s.action == "start-cook"]
    assert cooks == truth and set(cooks) == {"small-onion-soup", "large-onion-soup"}
    assert p.status is PerceptionStatus.SURE


def _reencode(frames: Sequence[np.ndarray], path: Path, fps: float, *, sigma: float, quality: int,
              seed: int = 0) -> Path:
    """The frames with Gaussian noise, through JPEG at ``quality``, written as mp4 again."""
    rng = np.random.default_rng(seed)
    h, w = frames[0].shape[:2]
    # a few noise fields, cycled: every frame gets other noise, for little time
    fields = [np.round(rng.normal(0, sigma, frames[0].shape)).astype(np.int16) for _ in range(7)]
    with VideoSink(path, (w, h), fps) as sink:
        for i, im in enumerate(frames):
            noisy = np.clip(im.astype(np.int16) + fields[i % len(fields)], 0, 255).astype(np.uint8)
            ok, buf = cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, quality])
            assert ok
            sink.write(cv2.imdecode(buf, cv2.IMREAD_COLOR))
    return path


def test_noisy_recompressed_video_is_perceived_exactly(demos: dict[str, Path], tmp_path: Path) -> None:
    name = "basic/onion-soup-one-agent"
    decoded = [f.image for f in load_frames(demos[name] / "demo.mp4")]
    video = _reencode(decoded, tmp_path / "noisy.mp4", 10, sigma=6.0, quality=55)
    p = perceive_overcooked(video, DOMAIN, KITCHEN / "problems" / f"{name}.pddl")
    assert_exact(p.states, [(a.name, a.args) for a in p.actions], demos[name] / "trace.json")
    assert p.status is PerceptionStatus.SURE


def test_heavy_noise_on_the_still_frames_is_read_exactly(demos: dict[str, Path]) -> None:
    # the reading itself, on the still frames: Gaussian noise of sigma 15, then JPEG quality 30
    name = "basic/two-onion-soups-two-pots"
    truth = load_trace(demos[name] / "trace.json")
    frames = load_frames(demos[name] / "demo.mp4")
    rng = np.random.default_rng(1)
    keys = []
    for i, (a, b) in enumerate(truth.still_frames):
        im = frames[(a + b) // 2].image
        noisy = np.clip(im + rng.normal(0, 15, im.shape), 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, 30])
        assert ok
        keys.append(Frame("noisy", i, float(i), cv2.imdecode(buf, cv2.IMREAD_COLOR)))
    p = perceive_overcooked(keys, DOMAIN, KITCHEN / "problems" / f"{name}.pddl")
    assert_exact(p.states, [(a.name, a.args) for a in p.actions], demos[name] / "trace.json")
    assert p.status is PerceptionStatus.SURE


def test_a_video_with_no_still_frame_is_a_clear_error(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    with VideoSink(tmp_path / "static.mp4", (160, 100), 10) as sink:
        for _ in range(20):
            sink.write(rng.integers(0, 256, (100, 160, 3), dtype=np.uint8))
    with pytest.raises(PerceptionError, match="no still segment"):
        perceive_overcooked(tmp_path / "static.mp4", DOMAIN,
                            KITCHEN / "problems" / "basic" / "onion-soup-one-agent.pddl")


def test_shrunk_frames_are_scaled_back_and_read(demos: dict[str, Path]) -> None:
    name = "basic/two-onion-soups-two-pots"
    frames = load_frames(demos[name] / "demo.mp4", keyframes=True, max_side=480)
    assert frames[0].size == (480, 300)
    p = perceive_overcooked(frames, DOMAIN, KITCHEN / "problems" / f"{name}.pddl", size=(640, 400))
    assert_exact(p.states, [(a.name, a.args) for a in p.actions], demos[name] / "trace.json")


def test_small_renders_are_perceived_exactly(tmp_path: Path) -> None:
    # 320x200: cells of 40 px or less, icons of 4 to 7 px
    problem = KITCHEN / "problems" / "intermediate" / "handover-dish.pddl"
    r = render_plan(DOMAIN_FILE, problem, plan_for(problem), tmp_path, size=(320, 200), fps=5, hold=0.6)
    p = perceive_overcooked(r.video, DOMAIN, problem)
    assert_exact(p.states, [(a.name, a.args) for a in p.actions], r.trace_file)


def test_a_lost_keyframe_is_bridged(demos: dict[str, Path]) -> None:
    name = "basic/onion-soup-one-agent"
    keys = load_frames(demos[name] / "demo.mp4", keyframes=True)
    p = perceive_overcooked(keys[:5] + keys[6:], DOMAIN, KITCHEN / "problems" / f"{name}.pddl")
    truth = load_trace(demos[name] / "trace.json")
    assert [(a.name, list(a.args)) for a in p.actions] == [(s.action, s.args) for s in truth.steps]
    assert FlagKind.BRIDGED in {f.kind for f in p.flags}
    assert [a.status for a in p.actions][4:6] == [ActionStatus.BRIDGED] * 2
    assert p.status is PerceptionStatus.UNSURE and 4 in p.to_trace().unsure


def test_frames_in_motion_or_damaged_are_flagged_not_guessed(demos: dict[str, Path]) -> None:
    name = "basic/onion-soup-one-agent"
    problem = KITCHEN / "problems" / f"{name}.pddl"
    truth = load_trace(demos[name] / "trace.json")
    walk = next(s for s in truth.steps if s.action == "move")
    frames = list(render_frames(DOMAIN_FILE, problem, [(s.action, s.args) for s in truth.steps]))
    mid = frames[(walk.frames[0] + walk.frames[1]) // 2]
    scene = KitchenScene.build(DOMAIN, hddl.parse_problem(problem), (640, 400), problem.read_text(encoding="utf-8"))
    view, flags = read_view(mid, scene)
    assert view is None and {f.kind for f in flags} & {FlagKind.OFF_POSITION, FlagKind.BLOCK_MISSING}
    # a cook painted over: not found
    still = frames[0].copy()
    x, y = scene.drawer.centre("l1")
    cv2.circle(still, (round(x), round(y)), round(scene.drawer.cell * 0.4), (214, 226, 228), -1)
    view, flags = read_view(still, scene)
    assert view is None and "cook alex not found" in flags[0].reason
    # a frame of another size
    view, flags = read_view(np.zeros((10, 10, 3), np.uint8), scene)
    assert view is None and flags[0].kind is FlagKind.INCONSISTENT
    # mid-motion keyframes inside a demonstration are flagged and bridged over
    keys = [Frame("k", i, float(i), im) for i, im in enumerate(
        [frames[s[0]] for s in truth.still_frames[:3]] + [mid] + [frames[s[0]] for s in truth.still_frames[3:]])]
    p = perceive_overcooked(keys, DOMAIN, problem)
    assert p.frames[3].atoms is None and p.frames[3].flags
    assert [(a.name, list(a.args)) for a in p.actions] == [(s.action, s.args) for s in truth.steps]


def test_errors_are_clear(tmp_path: Path) -> None:
    problem = KITCHEN / "problems" / "basic" / "onion-soup-one-agent.pddl"
    with pytest.raises(PerceptionError, match="no such file"):
        perceive_overcooked(tmp_path / "none.mp4", DOMAIN, problem)
    with pytest.raises(PerceptionError, match="not drawn by the Overcooked renderer"):
        perceive_overcooked([np.zeros((400, 640, 3), np.uint8)], ROOT / "examples" / "blocksworld" / "domain.pddl",
                            problem)
    with pytest.raises(PerceptionError, match="no such problem file"):
        perceive_overcooked([np.zeros((400, 640, 3), np.uint8)], DOMAIN, tmp_path / "p.pddl")
    # a variant whose actions change a predicate the perceiver cannot see
    text = DOMAIN_FILE.read_text(encoding="utf-8").replace("(delivered ?d))", "(delivered ?d) (tired ?a))")
    text = text.replace("(delivered ?d - dish)\n", "(delivered ?d - dish)\n    (tired ?a - agent)\n")
    with pytest.raises(PerceptionError, match="also change tired"):
        perceive_overcooked([np.zeros((400, 640, 3), np.uint8)], hddl.parse_domain(text), problem)
    blank = perceive_overcooked([np.zeros((400, 640, 3), np.uint8)], DOMAIN, problem)
    assert blank.status is PerceptionStatus.CUT and blank.actions == ()


# --------------------------------------------------------------------------------------------
# the learner's and the main job's use


def test_traces_for_demos_perceives_overcooked_and_reports_disagreement(demos: dict[str, Path], tmp_path: Path) -> None:
    name = "basic/onion-soup-one-agent"
    copy = tmp_path / "demo"
    shutil.copytree(demos[name], copy)
    data = json.loads((copy / "trace.json").read_text(encoding="utf-8"))
    data["problem_file"] = str(KITCHEN / "problems" / f"{name}.pddl")
    (copy / "trace.json").write_text(json.dumps(data), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        [t] = traces_for_demos([copy], DOMAIN)
    truth = load_trace(copy / "trace.json")
    assert t.actions == tuple((s.action, tuple(s.args)) for s in truth.steps) and t.unsure == ()
    [ok] = check_demos([copy], DOMAIN)
    assert ok.status is CheckStatus.AGREES and ok.actions == len(truth.steps)
    # trace.json says another cook moved: perception (from the pixels) disagrees, and says so
    data["steps"][1]["args"] = ["bob", *data["steps"][1]["args"][1:]]
    (copy / "trace.json").write_text(json.dumps(data), encoding="utf-8")
    with pytest.warns(PerceptionWarning, match=r"disagrees with .*trace\.json: action 1 perceived as \(move alex"):
        [t2] = traces_for_demos([copy], DOMAIN)
    assert t2.actions == t.actions  # the trace is the perceived one
    [bad] = check_demos([copy], DOMAIN)
    assert bad.status is CheckStatus.DISAGREES and "action 1" in bad.message
    # a video that cannot be read is a failed check, not an exception
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "demo.mp4").write_bytes(b"not a video")
    shutil.copy(copy / "trace.json", broken / "trace.json")
    [failed] = check_demos([broken], DOMAIN)
    assert failed.status is CheckStatus.FAILED and "demo.mp4" in failed.message
    # without the problem the kitchen cannot be laid out: a clear error
    data["problem_file"] = "no/such/problem.pddl"
    (broken / "trace.json").write_text(json.dumps(data), encoding="utf-8")
    shutil.copy(copy / "demo.mp4", broken / "demo.mp4")
    with pytest.raises(PerceptionError, match="needs its problem"):
        traces_for_demos([broken], DOMAIN)


@pytest.mark.corpus
def test_the_study_variant_is_read_from_trace_json_with_a_warning(corpora: Path, tmp_path: Path) -> None:
    study = hddl.parse_domain(corpora / "vision2htn" / "planning_files" / "overcooked" / "overcooked_domain.pddl")
    trace = tmp_path / "trace.json"
    trace.write_text(json.dumps({"format": "vision2htn-trace/1", "domain": "overcooked", "problem": "p",
                                 "objects": {"a": "agent"}, "initial_state": [], "steps": []}))
    (tmp_path / "demo.mp4").write_bytes(b"never opened")
    with pytest.warns(PerceptionWarning, match="actions also change .*read from trace.json"):
        [t] = traces_for_demos([tmp_path], study)
    assert t.actions == ()
    [c] = check_demos([tmp_path], study)
    assert c.status is CheckStatus.NOT_PERCEIVED and "cannot see" in c.message


def test_main_job_check_reports_without_crashing(demos: dict[str, Path], tmp_path: Path) -> None:
    from vision2htn.pipeline import _check_perception

    example = tmp_path / "example"
    example.mkdir()
    shutil.copy(DOMAIN_FILE, example / "domain.pddl")
    good = demos["basic/onion-soup-one-agent"]
    bad = tmp_path / "bad"
    shutil.copytree(good, bad)
    data = json.loads((bad / "trace.json").read_text(encoding="utf-8"))
    data["problem_file"] = str(KITCHEN / "problems" / "basic" / "onion-soup-one-agent.pddl")
    data["steps"] = data["steps"][:-1]
    (bad / "trace.json").write_text(json.dumps(data), encoding="utf-8")
    said: list[str] = []
    checks = _check_perception(example, [good / "demo.mp4", bad / "demo.mp4"], said.append)
    assert [c["status"] for c in checks] == ["agrees", "disagrees"]
    assert said[0] == "perception: 1 of 2 demonstration(s) perceived as in their trace.json"
    assert "perception disagrees" in said[1] and "actions perceived" in said[1]


# --------------------------------------------------------------------------------------------
# the quality bar: every demonstration of the example (all 11), exactly


@pytest.mark.slow
def test_every_example_demonstration_is_perceived_exactly(tmp_path: Path) -> None:
    result = make_demos(KITCHEN, out=tmp_path, counts={"basic": None, "intermediate": None, "hard": None})
    assert result.ok
    traces = sorted(tmp_path.glob("*/*/trace.json"))
    assert len(traces) == len(list((KITCHEN / "problems").glob("*/*.pddl"))) == 11
    checks = check_demos([tmp_path], DOMAIN)
    assert len(checks) == 11
    bad = [(c.demo, c.status.value, c.message) for c in checks
           if c.status not in (CheckStatus.AGREES, CheckStatus.AGREES_UNSURE)]
    assert bad == []


# --------------------------------------------------------------------------------------------
# any kitchen state the renderer draws: read back, or flagged — never read wrong


def _random_state(scene: KitchenScene, draw: st.DrawFn) -> frozenset[tuple[str, ...]]:
    r = scene.roles
    state: set[tuple[str, ...]] = set(scene.static)
    for a in scene.agents:
        state.add((r["at"], a, draw(st.sampled_from(scene.locations))))
    items = sorted(scene.look_of)
    dishes = [i for i in items if scene.drawer.item_kind(i) == "dish"]
    for h in (*scene.agents, *scene.tables):
        item = draw(st.none() | st.sampled_from(items))
        state.add((r["holding"], h, item) if item is not None else (r["empty"], h))
    for p in scene.pots:
        if draw(st.booleans()):
            state.add((r["potstage"], p, scene.stage_obj[draw(st.sampled_from(sorted(scene.stage_obj)))]))
            state.add((r["cooking"], p, draw(st.sampled_from(dishes))))
            state.update((r["inpot"], p, i, scene.count_obj[0]) for i in scene.ingredients)
        else:
            state.add((r["potidle"], p))
            state.update((r["inpot"], p, i, scene.count_obj[draw(st.sampled_from(sorted(scene.count_obj)))])
                         for i in scene.ingredients)
    state.update((r["delivered"], d) for d in dishes if draw(st.booleans()))
    return frozenset(state)


SCENES = {
    name: KitchenScene.build(DOMAIN, hddl.parse_problem(KITCHEN / "problems" / f"{name}.pddl"), (640, 400),
                             (KITCHEN / "problems" / f"{name}.pddl").read_text(encoding="utf-8"))
    for name in ("hard/three-agents-line", "basic/two-onion-soups-two-pots")
}


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), name=st.sampled_from(sorted(SCENES)), quality=st.sampled_from([95, 60]))
def test_any_drawn_state_is_read_back_or_flagged(data: st.DataObject, name: str, quality: int) -> None:
    scene = SCENES[name]
    state = data.draw(st.composite(lambda draw: _random_state(scene, draw))())
    ok, buf = cv2.imencode(".jpg", scene.drawer.start(state), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    view, flags = read_view(cv2.imdecode(buf, cv2.IMREAD_COLOR), scene)
    at = [loc for (p, *args) in state if p == scene.roles["at"] for loc in args[1:]]
    crowded = max(at.count(loc) for loc in at) > 2
    if view is None:
        # three cooks on one cell hide each other and their items: flagged, never guessed
        assert crowded and flags, [str(f) for f in flags]
        return
    assert scene.view_of(state).shows(view)
    assert state in scene.states_of(view)
