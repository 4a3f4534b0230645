"""The inputs of a run, read before any request: the PDDL domain, the annotated tasks, the
frames of the demonstrations, and what the semantic stage checks against (traces and problems).

Every problem here is a :class:`LearnError` naming the file.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

import hddl
from hddl import Domain, Problem, TaskAnnotations

from ..demos import demo_name
from ..prompts import FramePart, frame_caption
from .records import FramesInfo, LearnError
from .semantic import DemoTrace, SemanticContext, find_trace, load_demo_trace

__all__ = ["load_frame_parts", "read_check_problems", "read_domain", "read_tasks", "read_traces"]


def _source(obj: str | os.PathLike[str], what: str, placeholder: str) -> tuple[str, str]:
    """(text, label) of a path or of text given directly (it has a parenthesis or a line
    break); :class:`LearnError` naming ``what`` when the file cannot be read."""
    if isinstance(obj, os.PathLike) or ("(" not in obj and "\n" not in obj):
        path = Path(obj)
        try:
            return path.read_text("utf-8"), str(path)
        except OSError as exc:
            raise LearnError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    return str(obj), placeholder


def read_domain(domain: str | os.PathLike[str] | Domain) -> tuple[Domain, str, str]:
    """(AST, text for the prompt, a label) of the PDDL domain."""
    if isinstance(domain, Domain):
        return domain, hddl.dumps(domain, comments=True), domain.name
    text, label = _source(domain, "the PDDL domain", "<domain>")
    parsed = hddl.load(text, kind="domain", filename=label)
    if not isinstance(parsed.node, Domain) or not parsed.report.ok:
        raise LearnError(f"the PDDL domain {label} has errors:\n{parsed.report.to_text(summary=False)}")
    return parsed.node, text, label


def read_tasks(
    tasks: str | os.PathLike[str] | TaskAnnotations | None,
) -> tuple[TaskAnnotations | None, str | None, list[str]]:
    """(AST, text for the prompt, problems found) of the annotated tasks."""
    if tasks is None:
        return None, None, []
    if isinstance(tasks, TaskAnnotations):
        return tasks, hddl.dumps(tasks, comments=True), []
    text, label = _source(tasks, "the tasks file", "<tasks>")
    parsed = hddl.load(text, kind="tasks", filename=label)
    if not isinstance(parsed.node, TaskAnnotations):
        raise LearnError(f"no annotated tasks in {label}:\n{parsed.report.to_text(summary=False)}")
    # real task files have flaws (typos, undeclared types): keep what could be read, say so
    problems = [str(d) for d in parsed.report if d.severity.value != "info"]
    return parsed.node, text, problems


def load_frame_parts(
    demos: Sequence[str | os.PathLike[str]],
    *,
    fps: float | None,
    keyframes: bool,
    max_side: int | None,
    max_frames: int | None,
    jpeg_quality: int,
) -> tuple[list[FramePart], FramesInfo]:
    info = FramesInfo(
        sources=[str(d) for d in demos], fps=fps, keyframes=keyframes, max_side=max_side, max_frames=max_frames
    )
    if not demos:
        return [], info
    from ..frames import FramesError, encode_jpeg, load_frames

    t0 = time.perf_counter()
    try:
        frames = load_frames(
            [Path(d) for d in demos], fps=fps, keyframes=keyframes, max_side=max_side, max_frames=max_frames
        )
    except FramesError as exc:
        raise LearnError(str(exc)) from exc
    order = {str(Path(d)): i + 1 for i, d in enumerate(demos)}
    parts: list[FramePart] = []
    for n, f in enumerate(frames, 1):
        demo = order.get(str(Path(f.source)), 1)
        caption = frame_caption(demo, demo_name(f.source), n, len(frames), f.time)
        parts.append(FramePart(caption, encode_jpeg(f, quality=jpeg_quality)))
    info.count = len(parts)
    info.load_time_s = time.perf_counter() - t0
    return parts, info




def read_traces(demos: Sequence[str | os.PathLike[str]], pddl: Domain) -> tuple[list[DemoTrace], list[str]]:
    """The traces of the demonstrations that have one (``trace.json`` beside the video or in the
    demo folder), and notes about unreadable ones (which do not stop the run)."""
    traces: list[DemoTrace] = []
    notes: list[str] = []
    seen: set[Path] = set()
    for d in demos:
        path = find_trace(d)
        if path is None or path.resolve() in seen:
            continue
        seen.add(path.resolve())
        try:
            traces.append(load_demo_trace(path, pddl))
        except (OSError, ValueError) as exc:
            notes.append(f"trace {path}: not used for the semantic checks: {exc}")
    return traces, notes


#: goal-problem codes that blame the PDDL problem itself, not the domain
_FLAW_CODES = {"H940", "H941", "H942", "H945"}


def read_check_problems(
    problems: Sequence[str | os.PathLike[str]] | None, pddl: Domain | None = None,
) -> tuple[list[tuple[str, Problem]], list[str]]:
    """The demonstration problems (PDDL problem files, or folders of them) and notes about the
    ones left out: a problem that is flawed for the PDDL domain itself (an undeclared object, a
    malformed goal) says nothing about a learned domain."""
    out: list[tuple[str, Problem]] = []
    notes: list[str] = []
    for item in problems or ():
        p = Path(item)
        files = sorted(p.glob("*.pddl")) if p.is_dir() else [p]
        if p.is_dir() and not files:
            raise LearnError(f"check problems: no .pddl file in {p}")
        for f in files:
            try:
                text = f.read_text("utf-8")
            except OSError as exc:
                raise LearnError(f"cannot read the check problem {f}: {exc.strerror or exc}") from exc
            parsed = hddl.load(text, kind="problem", filename=str(f))
            if not isinstance(parsed.node, Problem) or not parsed.report.ok:
                raise LearnError(f"the check problem {f} has errors:\n{parsed.report.to_text(summary=False)}")
            flaw = _flaw(parsed.node, pddl) if pddl is not None else None
            if flaw is not None:
                notes.append(f"check problem {f}: not used for the semantic checks: {flaw}")
                continue
            out.append((f.stem, parsed.node))
    return out, notes


def _flaw(problem: Problem, pddl: Domain) -> str | None:
    try:
        hddl.build_goal_problem(pddl, problem, roots="all")
    except hddl.GoalProblemError as exc:
        for d in exc.diagnostics:
            if d.code in _FLAW_CODES and d.severity.value == "error":
                return str(d)
    return None


def semantic_context(
    traces: Sequence[DemoTrace],
    problems: Sequence[tuple[str, Problem]],
    tasks: TaskAnnotations | None,
    *,
    budget: float,
    max_insertions: int,
    roots: str,
    max_nodes: int | None = None,
) -> SemanticContext:
    return SemanticContext(tuple(traces), tuple(problems), tasks, budget=budget,
                           max_nodes=max_nodes, max_insertions=max_insertions, roots=roots)
