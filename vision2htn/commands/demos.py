"""``vision2htn demos``: regenerate an example's demonstration videos by level.

Examples::

    vision2htn demos examples/blocksworld
    vision2htn demos examples/overcooked --hard 3 --out /tmp/overcooked-demos --force

Plans come from the embedded planner with the example's reference domain (``domain.hddl``);
videos and traces go to ``<example>/demos/<level>/<problem>/`` with an ``index.json``.
Demonstrations whose inputs and settings did not change are kept (``--force`` renders all).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .render import _size

NAME = "vision2htn demos"


def _count(text: str) -> int | None:
    if text.lower() == "all":
        return None
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'all', got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'all', got {text!r}")
    return n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("example", metavar="EXAMPLE", help="example folder, e.g. examples/blocksworld")
    parser.add_argument("--out", metavar="DIR", help="where demonstrations go (default: EXAMPLE/demos)")
    parser.add_argument("--basic", type=_count, default=None, metavar="N", help="basic problems to render (default: all)")
    parser.add_argument("--intermediate", type=_count, default=None, metavar="N", help="intermediate problems (default: all)")
    parser.add_argument("--hard", type=_count, default=2, metavar="N", help="hard problems (default: %(default)s)")
    parser.add_argument("--size", type=_size, default=(640, 400), metavar="WxH", help="video size (default: 640x400)")
    parser.add_argument("--fps", type=float, default=10, help="frames per second (default: %(default)s)")
    parser.add_argument("--hold", type=float, default=1.0, metavar="SECONDS", help="how long each state is shown still (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=60, metavar="SECONDS", help="planner time limit per problem (default: %(default)s)")
    parser.add_argument("--force", action="store_true", help="render every demonstration again")


def run(args: argparse.Namespace) -> int:
    from ..render import RenderError
    from ..render.demos import DemoOutcome, DemoStatus, make_demos

    example = Path(args.example)
    if not example.is_dir():
        print(f"{NAME}: no such example folder: {example}", file=sys.stderr)
        return 2

    def report(o: DemoOutcome) -> None:
        if o.entry is not None:
            e = o.entry
            print(f"{o.status.value:<9} {e.level}/{o.problem.stem}: {e.actions} actions, "
                  f"{e.seconds:.1f} s video -> {e.video}")
        else:
            print(f"{o.status.value:<9} {o.level}/{o.problem.stem}: {o.message}", file=sys.stderr)

    counts = {"basic": args.basic, "intermediate": args.intermediate, "hard": args.hard}
    try:
        result = make_demos(
            example,
            out=args.out,
            counts=counts,
            size=args.size,
            fps=args.fps,
            hold=args.hold,
            timeout=args.timeout,
            force=args.force,
            progress=report,
        )
    except RenderError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    bad = [o for o in result.outcomes if o.status in (DemoStatus.NO_PLAN, DemoStatus.FAILED)]
    print(f"{len(result.outcomes) - len(bad)} of {len(result.outcomes)} demonstrations in {result.out}")
    return 1 if bad else 0
