"""Render a 40-action Blocksworld demonstration at 640x400 and 10 fps; print the seconds.

Usage::

    python benchmarks/render.py [--actions 40] [--runs 3] [--size 640x400] [--fps 10] [--out DIR]

The plan is a deterministic walk (seeded) through the 8-block problem
``examples/blocksworld/problems/hard/reverse-eight.pddl``: at every step one applicable
action is chosen among all ground actions, so the video is as long as a real 40-action plan
(every action moves a block).  The time covers everything ``render_plan`` does: parsing the
domain and problem, simulating the plan, drawing, encoding ``demo.mp4`` and writing
``trace.json``.  Goal: at most 5 s (median of the runs).  The video of the last run is kept
in ``--out`` (default: a temporary folder) for ``benchmarks/frames.py``.
"""

from __future__ import annotations

import argparse
import itertools
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "examples" / "blocksworld" / "domain.pddl"
PROBLEM = ROOT / "examples" / "blocksworld" / "problems" / "hard" / "reverse-eight.pddl"


def walk(actions: int, seed: int) -> list[tuple[str, tuple[str, ...]]]:
    """A plan of ``actions`` applicable actions from the problem's initial state."""
    import hddl
    from vision2htn.render import RenderError, World

    world = World(hddl.parse_domain(DOMAIN), hddl.parse_problem(PROBLEM))
    objects = [name for name, _ in world.objects.values()]
    rng = random.Random(seed)
    state = world.initial_state()
    previous = None  # the state before the last action
    plan: list[tuple[str, tuple[str, ...]]] = []
    for i in range(actions):
        options = []
        for action in world.domain.actions:
            for args in itertools.product(objects, repeat=len(action.parameters)):
                try:
                    after = world.apply(state, action.name, args, step=i)
                except RenderError:
                    continue
                options.append((action.name, tuple(args), after))
        # avoid undoing the last action at once where there is another choice
        fresh = [o for o in options if o[2] != previous]
        name, args, after = rng.choice(fresh or options)
        plan.append((name, args))
        previous, state = state, after
    return plan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--actions", type=int, default=40)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--size", default="640x400")
    ap.add_argument("--fps", type=float, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))

    from vision2htn.render import render_plan

    plan = walk(args.actions, args.seed)
    out = args.out or Path(tempfile.mkdtemp(prefix="render-bench-"))
    times = []
    result = None
    for _ in range(args.runs):
        started = time.perf_counter()
        result = render_plan(DOMAIN, PROBLEM, plan, out, size=(w, h), fps=args.fps)
        times.append(time.perf_counter() - started)
    assert result is not None
    med = statistics.median(times)
    print(f"{len(plan)} actions, {result.frames} frames ({result.duration:.1f} s of video) at "
          f"{w}x{h}, {args.fps:g} fps")
    print(f"render_plan: median {med:.2f} s, min {min(times):.2f} s, max {max(times):.2f} s "
          f"over {args.runs} runs ({result.frames / med:.0f} frames/s)")
    print(f"video: {result.video} ({result.video.stat().st_size / 1e6:.2f} MB)")
    print("goal <= 5 s:", "met" if med <= 5.0 else "NOT met")
    return 0 if med <= 5.0 else 1


if __name__ == "__main__":
    sys.exit(main())
