"""Renderers: plans to demonstration videos (``demo.mp4``) with a ground truth (``trace.json``).

>>> from vision2htn.render import render_plan, load_trace

See :func:`render_plan` and ``docs/demonstrations.md``.
"""

from __future__ import annotations

from .core import (
    DEFAULT_FPS,
    DEFAULT_HOLD,
    DEFAULT_SIZE,
    RENDERERS,
    PlanLike,
    Renderer,
    RenderResult,
    available_renderers,
    detect_renderer,
    get_renderer,
    load_domain,
    load_problem,
    read_plan,
    register_renderer,
    render_frames,
    render_plan,
)
from .state import RenderError, State, Step, World, simulate
from .trace import FORMAT, Trace, TraceStep, load_trace, write_trace

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HOLD",
    "DEFAULT_SIZE",
    "FORMAT",
    "RENDERERS",
    "PlanLike",
    "RenderError",
    "RenderResult",
    "Renderer",
    "State",
    "Step",
    "Trace",
    "TraceStep",
    "World",
    "available_renderers",
    "detect_renderer",
    "get_renderer",
    "load_domain",
    "load_problem",
    "load_trace",
    "read_plan",
    "register_renderer",
    "render_frames",
    "render_plan",
    "simulate",
    "write_trace",
]
