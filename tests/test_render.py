"""vision2htn.render: state applier, trace.json, Blocksworld and Overcooked renderers."""

from __future__ import annotations

import contextlib
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hddl
from vision2htn.frames import load_frames
from vision2htn.render import (
    RenderError,
    Trace,
    World,
    available_renderers,
    detect_renderer,
    load_trace,
    read_plan,
    render_frames,
    render_plan,
    simulate,
)
from vision2htn.render.blocksworld import BlocksworldLayout, block_colours, placement
from vision2htn.render.overcooked import parse_layout

FIX = Path(__file__).parent / "fixtures" / "render"
ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SMALL = (192, 120)

SUSSMAN = [
    ("unstack", ["c", "a"]),
    ("put-down", ["c"]),
    ("pick-up", ["b"]),
    ("stack", ["b", "c"]),
    ("pick-up", ["a"]),
    ("stack", ["a", "b"]),
]

ONION_SOUP = [
    ("pick-up-from-pile", ["alex", "onion-pile", "l1", "onion"]),
    ("move", ["alex", "l1", "l2"]),
    ("move", ["alex", "l2", "l3"]),
    ("add-to-pot", ["alex", "pot1", "l3", "onion", "n0", "n1"]),
    ("move", ["alex", "l3", "l2"]),
    ("move", ["alex", "l2", "l1"]),
    ("pick-up-from-pile", ["alex", "onion-pile", "l1", "onion"]),
    ("move", ["alex", "l1", "l2"]),
    ("move", ["alex", "l2", "l3"]),
    ("add-to-pot", ["alex", "pot1", "l3", "onion", "n1", "n2"]),
    ("start-cook", ["alex", "pot1", "l3", "onion-soup", "onion", "n2", "tomato", "n0", "n0", "stage1"]),
    ("cook", ["pot1", "stage1", "stage2"]),
    ("cook", ["pot1", "stage2", "stage3"]),
    ("move", ["alex", "l3", "l2"]),
    ("pick-up-from-pile", ["alex", "bowl-pile", "l2", "bowl"]),
    ("move", ["alex", "l2", "l3"]),
    ("pour-from-pot", ["alex", "pot1", "l3", "bowl", "onion-soup", "stage3"]),
    ("drop-off-to-delivery", ["alex", "delivery1", "l3", "onion-soup"]),
]
OVERCOOKED_BASIC = EXAMPLES / "overcooked" / "problems" / "basic" / "onion-soup-one-agent.pddl"


def world(domain: str, problem: str) -> World:
    return World(hddl.parse_domain(FIX / domain), hddl.parse_problem(FIX / problem))


def assert_one_keyframe_per_state(video: Path, trace: Trace) -> None:
    keys = load_frames(video, keyframes=True)
    spans = trace.still_frames
    assert len(keys) == len(spans) == len(trace.states())
    for key, (first, last) in zip(keys, spans, strict=True):
        assert first <= key.index <= last


# --------------------------------------------------------------------------------------------
# the state applier


def test_simulate_blocksworld() -> None:
    w = world("blocks-domain.pddl", "blocks-3.pddl")
    steps = simulate(w, SUSSMAN)
    final = w.spell_state(steps[-1].state)
    assert final == ["(clear a)", "(handempty)", "(on a b)", "(on b c)", "(ontable c)"]
    assert [s.action for s in steps] == [a for a, _ in SUSSMAN]


def test_precondition_failure_says_step_and_atom() -> None:
    w = world("blocks-domain.pddl", "blocks-3.pddl")
    with pytest.raises(RenderError, match=r"step 0 \(pick-up a\): precondition not satisfied: \(clear a\) is false"):
        simulate(w, [("pick-up", ["a"])])


@pytest.mark.parametrize(
    ("plan", "message"),
    [
        ([("fly", ["a"])], "unknown action 'fly'"),
        ([("pick-up", ["a", "b"])], "takes 1 arguments, got 2"),
        ([("pick-up", ["z"])], "unknown object 'z'"),
    ],
)
def test_bad_plan_steps(plan: list[tuple[str, list[str]]], message: str) -> None:
    w = world("blocks-domain.pddl", "blocks-3.pddl")
    with pytest.raises(RenderError, match=message):
        simulate(w, plan)


def test_conditional_and_universal_effects() -> None:
    w = world("move-domain.pddl", "move-3.pddl")
    # when: moving onto a marked block marks the moved one, onto an unmarked one does not
    assert "(marked c)" not in w.spell_state(simulate(w, [("move-onto", ["c", "a"])])[0].state)
    assert "(marked a)" in w.spell_state(simulate(w, [("move-onto", ["a", "b"])])[0].state)
    # forall effect
    steps = simulate(w, [("mark-all", [])])
    assert {"(marked a)", "(marked b)", "(marked c)"} <= set(w.spell_state(steps[0].state))
    # forall precondition: not every block is clear once a is on b
    with pytest.raises(RenderError, match=r"\(clear b\) is false"):
        simulate(w, [("move-onto", ["a", "b"]), ("mark-all", [])])
    with pytest.raises(RenderError, match=r"\(not \(= a a\)\) is false"):
        simulate(w, [("move-onto", ["a", "a"])])


def test_delete_before_add() -> None:
    # start-cook deletes and adds (in-pot pot1 tomato n0): the atom stays true
    d = hddl.parse_domain(EXAMPLES / "overcooked" / "domain.pddl")
    p = hddl.parse_problem(OVERCOOKED_BASIC)
    w = World(d, p)
    steps = simulate(w, ONION_SOUP[:11])
    assert "(in-pot pot1 tomato n0)" in w.spell_state(steps[-1].state)
    assert "(cooking pot1 onion-soup)" in w.spell_state(steps[-1].state)


def test_type_checks_arguments() -> None:
    d = hddl.parse_domain(EXAMPLES / "overcooked" / "domain.pddl")
    w = World(d, hddl.parse_problem(OVERCOOKED_BASIC))
    with pytest.raises(RenderError, match=r"l1 is a location, but \?a must be agent"):
        simulate(w, [("move", ["l1", "l1", "l2"])])


# --------------------------------------------------------------------------------------------
# plans


def test_read_plan_formats(tmp_path: Path) -> None:
    assert read_plan(FIX / "blocks-3.plan") == [(a, tuple(x)) for a, x in SUSSMAN]
    assert read_plan(FIX / "blocks-3.ipc") == [(a, tuple(x)) for a, x in SUSSMAN]
    numbered = tmp_path / "p.txt"
    numbered.write_text("0: (UNSTACK C A) [1]\n1: put-down c\n")
    assert read_plan(numbered) == [("UNSTACK", ("C", "A")), ("put-down", ("c",))]
    bad = tmp_path / "bad.txt"
    bad.write_text("(pick-up a\n")
    with pytest.raises(RenderError, match=r"bad.txt:1: unbalanced"):
        read_plan(bad)
    with pytest.raises(RenderError, match=r"no such plan file"):
        read_plan(tmp_path / "missing.txt")


# --------------------------------------------------------------------------------------------
# the Blocksworld renderer


def test_registry_and_detection() -> None:
    assert available_renderers() == ["blocksworld", "overcooked"]
    assert detect_renderer(hddl.parse_domain(FIX / "blocks-domain.pddl")) == "blocksworld"
    assert detect_renderer(hddl.parse_domain(FIX / "move-domain.pddl")) == "blocksworld"
    assert detect_renderer(hddl.parse_domain(EXAMPLES / "overcooked" / "domain.pddl")) == "overcooked"
    with pytest.raises(RenderError, match=r"no renderer draws domain 'lights'"):
        detect_renderer(hddl.parse_domain(FIX / "nothing-domain.pddl"))


def test_render_blocksworld(tmp_path: Path) -> None:
    result = render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", FIX / "blocks-3.plan",
                         tmp_path, size=SMALL, fps=10, hold=0.6)
    assert result.video == tmp_path / "demo.mp4" and result.video.stat().st_size > 0
    assert result.renderer == "blocksworld"
    trace = load_trace(tmp_path / "trace.json")
    assert trace == result.trace
    raw = json.loads((tmp_path / "trace.json").read_text())
    assert raw["format"] == "vision2htn-trace/1"
    assert raw["size"] == [192, 120] and raw["fps"] == 10
    assert raw["objects"] == {"a": "block", "b": "block", "c": "block"}
    assert raw["initial_state"] == sorted(raw["initial_state"])
    assert [s["action"] for s in raw["steps"]] == [a for a, _ in SUSSMAN]
    assert raw["steps"][-1]["state"][2] == "(on a b)"
    # the frames: stills and motions alternate, without gaps, to the end of the video
    spans = [tuple(trace.still_frames[0])]
    for step, still in zip(trace.steps, trace.still_frames[1:], strict=True):
        spans += [tuple(step.frames), tuple(still)]
    assert spans[0][0] == 0
    for (_, last), (first, _) in itertools.pairwise(spans):
        assert first == last + 1
    assert all(last - first + 1 == 6 for first, last in trace.still_frames)  # 0.6 s at 10 fps
    frames = load_frames(result.video)
    assert len(frames) == result.frames == trace.frame_count
    assert frames[0].size == SMALL
    assert_one_keyframe_per_state(result.video, trace)


def test_rendering_is_deterministic(tmp_path: Path) -> None:
    args = (FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", SUSSMAN[:3])
    a = list(render_frames(*args, size=SMALL, fps=8))
    b = list(render_frames(*args, size=SMALL, fps=8))
    assert len(a) == len(b) > 0
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    r1 = render_plan(*args, tmp_path / "one", size=SMALL, fps=8)
    r2 = render_plan(*args, tmp_path / "two", size=SMALL, fps=8)
    d1, d2 = load_frames(r1.video), load_frames(r2.video)
    assert len(d1) == len(d2) == len(a)
    assert all(np.array_equal(x.image, y.image) for x, y in zip(d1, d2, strict=True))
    assert r1.trace == r2.trace


def test_raw_frames_show_the_states() -> None:
    frames = list(render_frames(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", SUSSMAN[:1],
                                size=SMALL, fps=10, hold=1.0))
    first, last = frames[0], frames[-1]
    layout = BlocksworldLayout.build(["a", "b", "c"], SMALL)
    colours = block_colours(["a", "b", "c"])
    # c stands on a at first; at the end it hangs in the gripper at the carrying height
    x0, y0, x1, _y1 = layout.block_rect(layout.slot_of("a"), 1)
    cx, cy = (x0 + x1) // 2, y0 + 2
    assert tuple(first[cy, cx]) == colours["c"]
    assert tuple(last[cy, cx]) != colours["c"]
    hx = layout.slot_x[layout.slot_of("a")]
    assert tuple(last[layout.carry_top + 2, hx - layout.block_w // 2 + 3]) == colours["c"]


def test_one_move_domain_motion_from_state_change(tmp_path: Path) -> None:
    result = render_plan(FIX / "move-domain.pddl", FIX / "move-3.pddl",
                         [("move-onto", ["a", "b"]), ("move-to-table", ["a", "b"])],
                         tmp_path, size=SMALL, fps=10, hold=0.5)
    assert len(result.trace.still_frames) == 3
    assert all(s.frames[1] > s.frames[0] for s in result.trace.steps)
    assert_one_keyframe_per_state(result.video, result.trace)


def test_block_colours_fixed_and_distinct() -> None:
    a = block_colours(["A", "B", "C", "D", "E", "F", "G", "H"])
    assert len(set(a.values())) == 8
    assert block_colours(["H", "A"])["A"] == a["A"]
    many = block_colours([f"b{i}" for i in range(12)])
    assert len(set(many.values())) == 12


def test_placement_rejects_impossible_states() -> None:
    with pytest.raises(RenderError, match=r"no support under"):
        placement(frozenset({("on", "a", "b"), ("on", "b", "a")}), ["a", "b"])


def test_layout_too_small() -> None:
    with pytest.raises(RenderError, match=r"too small"):
        BlocksworldLayout.build([f"b{i}" for i in range(8)], (40, 30))


def test_render_errors(tmp_path: Path) -> None:
    with pytest.raises(RenderError, match=r"no such domain file"):
        render_plan(tmp_path / "none.pddl", FIX / "blocks-3.pddl", [], tmp_path)
    with pytest.raises(RenderError, match=r"precondition not satisfied"):
        render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", [("pick-up", ["a"])], tmp_path)
    with pytest.raises(RenderError, match=r"cannot open a video writer"):
        render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", [], tmp_path,
                    size=SMALL, video_name="demo.unknowncontainer")
    assert not list(tmp_path.glob("*.tmp*"))  # no temporary file left behind
    with pytest.raises(RenderError, match="must be even, got 201x120"):
        render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", [], tmp_path, size=(201, 120))


def test_empty_plan_is_one_still(tmp_path: Path) -> None:
    result = render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", [], tmp_path,
                         size=SMALL, fps=5, hold=1.0)
    assert result.trace.still_frames == [(0, 4)] and result.trace.steps == []


# --------------------------------------------------------------------------------------------
# the Overcooked renderer


def test_render_overcooked(tmp_path: Path) -> None:
    result = render_plan(EXAMPLES / "overcooked" / "domain.pddl", OVERCOOKED_BASIC, ONION_SOUP,
                         tmp_path, size=(200, 120), fps=8, hold=0.5)
    assert result.renderer == "overcooked"
    trace = result.trace
    assert trace.objects["alex"] == "agent"
    assert "(delivered onion-soup)" in trace.steps[-1].state
    assert len(trace.still_frames) == len(ONION_SOUP) + 1
    assert_one_keyframe_per_state(result.video, trace)


def test_overcooked_without_layout_comments_gets_one(tmp_path: Path) -> None:
    text = OVERCOOKED_BASIC.read_text()
    stripped = "\n".join(line for line in text.splitlines() if "layout:" not in line)
    problem = tmp_path / "no-layout.pddl"
    problem.write_text(stripped)
    frames = list(render_frames(EXAMPLES / "overcooked" / "domain.pddl", problem,
                                ONION_SOUP[:2], size=(200, 120), fps=5))
    assert frames and frames[0].shape == (120, 200, 3)


def test_overcooked_layout_from_ast_comments() -> None:
    # an AST (no file text): the layout comes from the comments attached to the problem
    d = hddl.parse_domain(EXAMPLES / "overcooked" / "domain.pddl")
    p = hddl.parse_problem(OVERCOOKED_BASIC)
    a = list(render_frames(d, p, ONION_SOUP[:1], size=(200, 120), fps=5))
    b = list(render_frames(d, OVERCOOKED_BASIC, ONION_SOUP[:1], size=(200, 120), fps=5))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize(
    ("lines", "message"),
    [
        (["; layout: location l1 1 1"], "no 'grid W H' line"),
        (["; layout: grid 3 2", "; layout: location l1 5 1"], "outside the 3x2 grid"),
        (["; layout: grid 3 2", "; layout: location l1 1 1", "; layout: pot p 1 1"], "share the layout cell"),
        (["; layout: grid 3 2", "; layout: oven o 1 1"], "expected 'grid W H'"),
        (["; layout: grid 3 x"], "integers"),
    ],
)
def test_layout_errors(lines: list[str], message: str) -> None:
    with pytest.raises(RenderError, match=message):
        parse_layout(lines)


# --------------------------------------------------------------------------------------------
# the study's own domains (their variants render too)


@pytest.mark.corpus
def test_study_blocksworld_variant(corpora: Path, tmp_path: Path) -> None:
    bw = corpora / "vision2htn" / "planning_files" / "blocksworld"
    plan = [("Pickup", ["B"]), ("Stack", ["B", "A"]), ("Pickup", ["C"]), ("Stack", ["C", "B"])]
    result = render_plan(bw / "blocksworld_domain.pddl", bw / "pddl_problems" / "basic" / "1_2.pddl",
                         plan, tmp_path, size=SMALL, fps=5, hold=0.6)
    assert result.renderer == "blocksworld"
    assert "(on C B)" in result.trace.steps[-1].state
    assert_one_keyframe_per_state(result.video, result.trace)


@pytest.mark.corpus
def test_study_overcooked_variant(corpora: Path, tmp_path: Path) -> None:
    # markers for empty hands, piles "at" a location, pot-status along cooking-progress
    oc = corpora / "vision2htn" / "planning_files" / "overcooked"
    problem = oc / "pddl_problems" / "basic" / "prob_onion_1loc_2pot_1dev.pddl"
    result = render_plan(oc / "overcooked_domain.pddl", problem, FIX / "study-onion-soup.plan",
                         tmp_path, size=(200, 160), fps=8, hold=0.5)
    assert result.renderer == "overcooked"
    assert "(delivered soup1)" in result.trace.steps[-1].state
    assert_one_keyframe_per_state(result.video, result.trace)


# --------------------------------------------------------------------------------------------
# a property: any applicable Blocksworld plan gives one keyframe per state


def _walk(w: World, choices: list[int]) -> list[tuple[str, list[str]]]:
    """Applicable actions picked by ``choices`` (indices into the sorted applicable ones)."""
    import itertools

    objects = sorted(name for name, _ in w.objects.values())
    state = w.initial_state()
    plan: list[tuple[str, list[str]]] = []
    for i, c in enumerate(choices):
        options = []
        for a in w.domain.actions:
            for args in itertools.product(objects, repeat=len(a.parameters)):
                with contextlib.suppress(RenderError):
                    options.append((a.name, list(args), w.apply(state, a.name, args, step=i)))
        name, args, state = options[c % len(options)]
        plan.append((name, args))
    return plan


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.integers(min_value=0, max_value=50), min_size=1, max_size=5))
def test_any_plan_one_keyframe_per_state(tmp_path: Path, choices: list[int]) -> None:
    w = world("blocks-domain.pddl", "blocks-3.pddl")
    plan = _walk(w, choices)
    out = tmp_path / "-".join(map(str, choices))
    result = render_plan(FIX / "blocks-domain.pddl", FIX / "blocks-3.pddl", plan, out,
                         size=(160, 100), fps=6, hold=0.5)
    assert len(result.trace.steps) == len(plan)
    assert_one_keyframe_per_state(result.video, result.trace)
