"""The renderer API: plans to demonstration videos with a ground-truth trace.

:func:`render_plan` loads the domain and problem (ASTs or paths), simulates the plan from the
problem's ``:init`` (:mod:`vision2htn.render.state`), picks a renderer for the domain from a
registry keyed by name (``"blocksworld"``, ``"overcooked"``; detected from the domain's
predicates and actions unless named), and writes ``demo.mp4`` and ``trace.json`` into a folder.

Every video alternates *still segments* (one per state, held ``hold`` seconds, so keyframes are
clear) and *motion* (the action being carried out).  The trace records both, frame by frame.

>>> from vision2htn.render import available_renderers
>>> available_renderers()
['blocksworld', 'overcooked']
"""

from __future__ import annotations

import abc
import importlib
import re
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import numpy.typing as npt

import hddl
from hddl import Domain, Plan, Problem

from .state import RenderError, State, Step, World, simulate
from .trace import Trace, TraceStep, write_trace
from .video import VideoSink

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HOLD",
    "DEFAULT_SIZE",
    "RENDERERS",
    "PlanLike",
    "RenderResult",
    "Renderer",
    "available_renderers",
    "detect_renderer",
    "get_renderer",
    "load_domain",
    "load_problem",
    "read_plan",
    "register_renderer",
    "render_frames",
    "render_plan",
]

Image = npt.NDArray[np.uint8]
PlanLike = Plan | Sequence[tuple[str, Sequence[str]]] | str | Path

DEFAULT_SIZE = (640, 400)
DEFAULT_FPS = 10
#: seconds each state is shown still
DEFAULT_HOLD = 1.0


class Renderer(abc.ABC):
    """Draws one domain's states and the motion of its actions.

    A renderer is made for one problem (its objects and layout), then asked for the still image
    of the initial state and, for every action, for the motion frames and the still image of the
    state after it.  It may keep its own state (where the gripper is), so calls come in order.
    Drawing must be deterministic: the same calls give the same pixels.  Every image returned
    is a new array that the renderer does not change afterwards (frames are encoded in a
    background thread).
    """

    #: the registry key
    name: ClassVar[str]
    #: bumped whenever the look changes, so saved demonstrations know they are out of date
    version: ClassVar[int] = 1

    def __init__(
        self,
        world: World,
        *,
        size: tuple[int, int],
        fps: float,
        seed: int = 0,
        problem_text: str | None = None,
    ) -> None:
        self.world = world
        self.size = (int(size[0]), int(size[1]))
        self.fps = float(fps)
        self.seed = seed
        self.problem_text = problem_text

    @classmethod
    @abc.abstractmethod
    def detect(cls, domain: Domain) -> bool:
        """Whether this renderer can draw ``domain`` (judged from predicates and actions)."""

    @abc.abstractmethod
    def start(self, state: State) -> Image:
        """The still image of the initial state."""

    @abc.abstractmethod
    def act(self, before: State, step: Step) -> tuple[Iterable[Image], Image]:
        """The motion frames of ``step`` (from ``before`` to ``step.state``) and the still image
        of the state after it."""


# --------------------------------------------------------------------------------------------
# registry

#: renderer name -> "module:Class" (imported when first used) or the class itself
RENDERERS: dict[str, str | type[Renderer]] = {
    "blocksworld": "vision2htn.render.blocksworld:BlocksworldRenderer",
    "overcooked": "vision2htn.render.overcooked:OvercookedRenderer",
}


def register_renderer(name: str, renderer: str | type[Renderer]) -> None:
    """Add (or replace) a renderer under ``name``: a class or a ``"module:Class"`` path."""
    RENDERERS[name] = renderer


def available_renderers() -> list[str]:
    return sorted(RENDERERS)


def get_renderer(name: str) -> type[Renderer]:
    """The renderer class registered as ``name``."""
    entry = RENDERERS.get(name)
    if entry is None:
        raise RenderError(
            f"unknown renderer {name!r} (available: {', '.join(available_renderers())})"
        )
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        cls = getattr(importlib.import_module(module), attr)
        RENDERERS[name] = cls
        return cls  # type: ignore[no-any-return]
    return entry


def detect_renderer(domain: Domain) -> str:
    """The name of the first registered renderer (by name) that can draw ``domain``."""
    for name in available_renderers():
        if get_renderer(name).detect(domain):
            return name
    raise RenderError(
        f"no renderer draws domain {domain.name!r} (available: "
        f"{', '.join(available_renderers())}; none matches its predicates and actions)"
    )


# --------------------------------------------------------------------------------------------
# loading inputs


def _parse_file(path: Path, kind: str) -> tuple[object, str]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RenderError(f"no such {kind} file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RenderError(f"cannot read {kind} file {path}: {exc}") from None
    parse = hddl.parse_domain if kind == "domain" else hddl.parse_problem
    try:
        return parse(text, filename=str(path)), text
    except hddl.ParseError as exc:
        raise RenderError(f"cannot parse {kind} file {path}:\n{exc}") from None


def load_domain(domain: Domain | str | Path) -> Domain:
    """A domain AST, from an AST or a file path."""
    if isinstance(domain, Domain):
        return domain
    node, _ = _parse_file(Path(domain), "domain")
    assert isinstance(node, Domain)
    return node


def load_problem(problem: Problem | str | Path) -> tuple[Problem, str | None, str]:
    """A problem AST, its source text (``None`` for an AST) and its path (``""`` for an AST)."""
    if isinstance(problem, Problem):
        return problem, None, ""
    path = Path(problem)
    node, text = _parse_file(path, "problem")
    assert isinstance(node, Problem)
    return node, text, str(path)


_LINE_NUMBER = re.compile(r"^\s*\d+\s*[:.]\s*")
_COST = re.compile(r"\s*\[[^\]]*\]\s*$")


def read_plan(path: str | Path) -> list[tuple[str, tuple[str, ...]]]:
    """The actions of a plan file, in order.

    Reads the IPC 2020 format (``==>`` … ``<==``, with ``hddl.parse_plan``) and plain lists of
    actions one per line: ``(pickup a)``, ``pickup a``, ``0: (PICKUP A) [1]``; ``;`` starts a
    comment.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "plan.txt"
    >>> _ = p.write_text("; a plan\\n(pickup a)\\n1: (stack a b) [1]\\n")
    >>> read_plan(p)
    [('pickup', ('a',)), ('stack', ('a', 'b'))]
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RenderError(f"no such plan file: {p}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RenderError(f"cannot read plan file {p}: {exc}") from None
    if "==>" in text:
        try:
            plan = hddl.parse_plan(p)
        except hddl.ParseError as exc:
            raise RenderError(f"cannot parse plan file {p}:\n{exc}") from None
        return [(name, tuple(args)) for name, args in plan.actions]
    out: list[tuple[str, tuple[str, ...]]] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        line = _COST.sub("", _LINE_NUMBER.sub("", line)).strip()
        if line.startswith("(") != line.endswith(")"):
            raise RenderError(f"{p}:{lineno}: unbalanced parentheses in plan line {raw.strip()!r}")
        words = line.strip("()").split()
        if not words or "(" in line[1:-1] or ")" in line[1:-1]:
            raise RenderError(
                f"{p}:{lineno}: expected an action like '(name arg ...)', got {raw.strip()!r}"
            )
        out.append((words[0], tuple(words[1:])))
    return out


def _plan_actions(plan: PlanLike) -> list[tuple[str, tuple[str, ...]]]:
    if isinstance(plan, Plan):
        return [(name, tuple(args)) for name, args in plan.actions]
    if isinstance(plan, (str, Path)):
        return read_plan(plan)
    out = []
    for item in plan:
        name, args = item
        out.append((str(name), tuple(str(a) for a in args)))
    return out


# --------------------------------------------------------------------------------------------
# producing frames


@dataclass(frozen=True)
class RenderResult:
    """What :func:`render_plan` wrote."""

    video: Path
    trace_file: Path
    trace: Trace
    #: the renderer that drew it
    renderer: str
    frames: int
    #: seconds of wall time the rendering took
    elapsed: float

    @property
    def duration(self) -> float:
        """Seconds of video."""
        return self.frames / float(self.trace.fps)


class _Film:
    """Feeds frames to a sink and records the trace's frame spans."""

    def __init__(self, emit: Callable[[Image, int], None], hold_frames: int) -> None:
        self.emit = emit
        self.hold_frames = hold_frames
        self.count = 0
        self.stills: list[tuple[int, int]] = []

    def still(self, image: Image) -> None:
        self.emit(image, self.hold_frames)
        self.stills.append((self.count, self.count + self.hold_frames - 1))
        self.count += self.hold_frames

    def motion(self, images: Iterable[Image]) -> tuple[int, int]:
        first = self.count
        for im in images:
            self.emit(im, 1)
            self.count += 1
        # an action without motion is pinned to the frame before it
        return (first, self.count - 1) if self.count > first else (max(0, first - 1),) * 2


def _prepare(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    plan: PlanLike,
    renderer: str | None,
) -> tuple[World, list[Step], type[Renderer], str | None, str]:
    dom = load_domain(domain)
    prob, text, path = load_problem(problem)
    world = World(dom, prob)
    steps = simulate(world, _plan_actions(plan))
    cls = get_renderer(renderer or detect_renderer(dom))
    return world, steps, cls, text, path


def _film(
    world: World,
    steps: Sequence[Step],
    drawer: Renderer,
    emit: Callable[[Image, int], None],
    hold_frames: int,
) -> tuple[list[TraceStep], list[tuple[int, int]], int]:
    film = _Film(emit, hold_frames)
    state = world.initial_state()
    film.still(drawer.start(state))
    trace_steps: list[TraceStep] = []
    for step in steps:
        motion, still = drawer.act(state, step)
        span = film.motion(motion)
        if step.state != state:
            film.still(still)
        trace_steps.append(
            TraceStep(
                index=step.index,
                action=step.action,
                args=list(step.args),
                state=world.spell_state(step.state),
                frames=span,
            )
        )
        state = step.state
    return trace_steps, film.stills, film.count


def _hold_frames(hold: float, fps: float) -> int:
    if not hold > 0:
        raise RenderError(f"hold must be a positive number of seconds, got {hold}")
    return max(1, round(hold * fps))


def _check(size: tuple[int, int], fps: float) -> None:
    if len(size) != 2 or min(size) < 16:
        raise RenderError(f"size must be (width, height) of at least 16x16, got {size}")
    if size[0] % 2 or size[1] % 2:
        # mp4v stores colour at half resolution: an odd size would be cropped by the encoder
        raise RenderError(f"width and height must be even, got {size[0]}x{size[1]}")
    if not fps > 0:
        raise RenderError(f"fps must be positive, got {fps}")


def render_frames(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    plan: PlanLike,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    seed: int = 0,
    hold: float = DEFAULT_HOLD,
    renderer: str | None = None,
) -> Iterator[Image]:
    """The raw frames :func:`render_plan` would encode, one array per frame (for tests and
    custom encoders; held frames repeat the same array)."""
    _check(size, fps)
    world, steps, cls, text, _ = _prepare(domain, problem, plan, renderer)
    drawer = cls(world, size=size, fps=fps, seed=seed, problem_text=text)
    frames: list[tuple[Image, int]] = []
    _film(world, steps, drawer, lambda im, n: frames.append((im, n)), _hold_frames(hold, fps))
    for im, n in frames:
        for _ in range(n):
            yield im


def render_plan(
    domain: Domain | str | Path,
    problem: Problem | str | Path,
    plan: PlanLike,
    out_dir: str | Path,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    seed: int = 0,
    hold: float = DEFAULT_HOLD,
    renderer: str | None = None,
    video_name: str = "demo.mp4",
    trace_name: str = "trace.json",
) -> RenderResult:
    """Render ``plan`` on ``problem`` as ``out_dir/demo.mp4`` with ``out_dir/trace.json``.

    ``domain`` and ``problem`` are ASTs or file paths; ``plan`` an ``hddl.Plan``, a list of
    ``(action, args)`` or a plan file.  ``size`` is ``(width, height)``; ``hold`` the seconds
    each state is shown still; ``renderer`` a registry name (default: detected from the domain);
    ``video_name`` and ``trace_name`` the files written in ``out_dir`` (an absolute
    ``trace_name`` puts the trace elsewhere).
    Raises :class:`RenderError` for an input that cannot be rendered (unknown action, a plan
    step whose precondition fails, a domain no renderer draws, a video that cannot be written).

    >>> import hddl, tempfile
    >>> d = hddl.parse_domain('''(define (domain bw)
    ...   (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
    ...   (:action pickup :parameters (?x) :precondition (and (clear ?x) (ontable ?x) (handempty))
    ...    :effect (and (holding ?x) (not (ontable ?x)) (not (clear ?x)) (not (handempty)))))''')
    >>> p = hddl.parse_problem('''(define (problem p) (:domain bw) (:objects a)
    ...   (:init (ontable a) (clear a) (handempty)))''')
    >>> r = render_plan(d, p, [("pickup", ["a"])], tempfile.mkdtemp(), size=(160, 100))
    >>> r.renderer, r.trace.still_frames, r.trace.steps[0].state
    ('blocksworld', [(0, 9), (19, 28)], ['(holding a)'])
    """
    _check(size, fps)
    started = time.perf_counter()
    world, steps, cls, text, path = _prepare(domain, problem, plan, renderer)
    drawer = cls(world, size=size, fps=fps, seed=seed, problem_text=text)
    out = Path(out_dir)
    sink = VideoSink(out / video_name, size, fps)
    try:
        trace_steps, stills, count = _film(
            world, steps, drawer, sink.write, _hold_frames(hold, fps)
        )
        video = sink.close()
    except BaseException:
        sink.abort()
        raise
    fps_value: int | float = int(fps) if float(fps).is_integer() else float(fps)
    trace = Trace(
        domain=world.domain.name,
        problem=world.problem.name,
        problem_file=path,
        fps=fps_value,
        size=(int(size[0]), int(size[1])),
        objects={spelled: t for spelled, t in world.objects.values()},
        initial_state=world.spell_state(world.initial_state()),
        steps=trace_steps,
        still_frames=stills,
    )
    trace_file = write_trace(trace, out / trace_name)
    return RenderResult(
        video=video,
        trace_file=trace_file,
        trace=trace,
        renderer=cls.name,
        frames=count,
        elapsed=time.perf_counter() - started,
    )
