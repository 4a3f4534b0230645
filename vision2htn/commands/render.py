"""``vision2htn render``: render a plan of a problem as a demonstration video.

Examples::

    vision2htn render examples/blocksworld/problems/basic/reverse-three.pddl \\
        --plan plan.txt -o out/demo.mp4
    vision2htn render problem.pddl --plan plan.ipc --domain domain.pddl -o demo.mp4 --fps 10

The plan is an IPC 2020 plan file (``==>`` ... ``<==``) or a list of actions one per line
(``(pickup a)``).  Without ``--domain``, ``domain.pddl`` (else ``domain.hddl``) is looked for
beside the problem and up to three folders above it.  ``trace.json`` is written next to the
video unless ``--trace`` names another file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "vision2htn render"


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x400, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size must be at least 16x16, got {text!r}")
    if w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"width and height must be even, got {text!r}")
    return w, h


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM", help="the PDDL (or HDDL) problem file")
    parser.add_argument("--plan", required=True, metavar="PLAN", help="plan file (IPC 2020 or one action per line)")
    parser.add_argument("--domain", metavar="D", help="the domain file (default: found beside the problem)")
    parser.add_argument("-o", "--output", default="demo.mp4", metavar="VIDEO", help="video to write (default: %(default)s)")
    parser.add_argument("--trace", metavar="JSON", help="trace to write (default: trace.json next to the video)")
    parser.add_argument("--size", type=_size, default=(640, 400), metavar="WxH", help="video size (default: 640x400)")
    parser.add_argument("--fps", type=float, default=10, help="frames per second (default: %(default)s)")
    parser.add_argument("--hold", type=float, default=1.0, metavar="SECONDS", help="how long each state is shown still (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed for renderers that use one (default: %(default)s)")
    parser.add_argument("--renderer", metavar="NAME", help="renderer to use (default: detected from the domain)")


def find_domain(problem: Path) -> Path | None:
    """``domain.pddl`` (else ``domain.hddl``) beside ``problem`` or up to three folders above."""
    folder = problem.resolve().parent
    for _ in range(4):
        for name in ("domain.pddl", "domain.hddl"):
            if (folder / name).is_file():
                return folder / name
        if folder.parent == folder:
            break
        folder = folder.parent
    return None


def run(args: argparse.Namespace) -> int:
    from ..render import RenderError, read_plan, render_plan

    problem = Path(args.problem)
    for label, path in (("problem", problem), ("plan", Path(args.plan))):
        if not path.is_file():
            print(f"{NAME}: no such {label} file: {path}", file=sys.stderr)
            return 2
    found = Path(args.domain) if args.domain else find_domain(problem)
    if found is None:
        print(f"{NAME}: no domain.pddl or domain.hddl near {problem}; give --domain", file=sys.stderr)
        return 2
    if not found.is_file():
        print(f"{NAME}: no such domain file: {found}", file=sys.stderr)
        return 2
    domain: Path = found
    video = Path(args.output)
    if video.suffix.lower() not in (".mp4", ".m4v", ".mov"):
        print(f"{NAME}: the video must be an .mp4 file, got {video}", file=sys.stderr)
        return 2
    trace = Path(args.trace) if args.trace else video.parent / "trace.json"
    try:
        plan = read_plan(args.plan)
        result = render_plan(
            domain,
            problem,
            plan,
            video.parent,
            size=args.size,
            fps=args.fps,
            seed=args.seed,
            hold=args.hold,
            renderer=args.renderer,
            video_name=video.name,
            trace_name=str(trace.resolve()),
        )
    except RenderError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 1
    t = result.trace
    print(
        f"{result.video}: {len(t.steps)} actions, {result.frames} frames "
        f"({result.duration:.1f} s at {t.fps:g} fps, {t.size[0]}x{t.size[1]}), "
        f"{len(t.still_frames)} still states; trace {result.trace_file} "
        f"[{result.renderer}, {result.elapsed:.2f} s]"
    )
    return 0
