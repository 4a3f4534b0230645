"""Frame extraction speed on a rendered 640x400 demonstration; print frames per second.

Usage::

    python benchmarks/frames.py [VIDEO] [--runs 3]

Without ``VIDEO`` a 40-action Blocksworld demonstration is rendered first (as in
``benchmarks/render.py``).  Timed, each the median of the runs:

- ``load_frames(video)``: every frame decoded into a list (the goal: >= 200 frames/s);
- ``load_frames(video, fps=1)``: sampled at 1 fps, the study's Blocksworld rate (frames/s of
  *video* processed);
- ``load_frames(video, keyframes=True)``: still segments and SSIM de-duplication;
- ``load_frames(video, fps=1, max_side=768, max_frames=40)`` followed by JPEG encoding of each
  frame, what a model request needs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def timed(fn: Callable[[], object], runs: int) -> tuple[float, object]:
    times = []
    value: object = None
    for _ in range(runs):
        started = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - started)
    return statistics.median(times), value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("video", nargs="?", type=Path)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)

    from vision2htn.frames import encode_jpeg, load_frames

    video = args.video
    if video is None:
        import render as render_bench  # benchmarks/render.py

        from vision2htn.render import render_plan

        out = Path(tempfile.mkdtemp(prefix="frames-bench-"))
        result = render_plan(render_bench.DOMAIN, render_bench.PROBLEM, render_bench.walk(40, 0), out)
        video = result.video
    total = len(load_frames(video))
    print(f"{video}: {total} frames")

    t_all, frames = timed(lambda: load_frames(video), args.runs)
    print(f"every frame:        {t_all:.3f} s, {total / t_all:.0f} frames/s")
    t_1, sampled = timed(lambda: load_frames(video, fps=1), args.runs)
    assert isinstance(sampled, list)
    print(f"1 fps sampling:     {t_1:.3f} s, {total / t_1:.0f} video frames/s ({len(sampled)} kept)")
    t_k, keys = timed(lambda: load_frames(video, keyframes=True), args.runs)
    assert isinstance(keys, list)
    print(f"keyframes:          {t_k:.3f} s, {total / t_k:.0f} video frames/s ({len(keys)} kept)")

    def request() -> int:
        fs = load_frames(video, fps=1, max_side=768, max_frames=40)
        return sum(len(encode_jpeg(f, 85)) for f in fs)

    t_r, size = timed(request, args.runs)
    print(f"request (40 JPEG):  {t_r:.3f} s ({size} bytes)")
    ok = total / t_all >= 200
    print("goal >= 200 frames/s:", "met" if ok else "NOT met")
    del frames
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
