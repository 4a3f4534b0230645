"""Perception of every committed Blocksworld demonstration: exactness and time.

Usage::

    python benchmarks/perceive.py [DEMOS_FOLDER] [--runs 3]

``DEMOS_FOLDER`` defaults to ``examples/blocksworld/demos`` (its ``index.json`` lists the
demonstrations).  For each demonstration, the median of the runs of

- keyframe extraction: ``load_frames(video, keyframes=True)``;
- reading: ``perceive_blocksworld`` on those keyframes (states from pixels, actions inferred);

and whether the perceived states and actions equal ``trace.json`` exactly.  Exits 1 when any
demonstration is not perceived exactly.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("demos", nargs="?", type=Path, default=ROOT / "examples" / "blocksworld" / "demos")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)

    import hddl
    from vision2htn.frames import load_frames
    from vision2htn.perceive import perceive_blocksworld
    from vision2htn.render import load_trace

    example = args.demos.parent
    domain = hddl.parse_domain(example / "domain.pddl")
    index = json.loads((args.demos / "index.json").read_text(encoding="utf-8"))
    rows = []
    exact_all = True
    for entry in index["demos"]:
        video, trace_file = args.demos / entry["video"], args.demos / entry["trace"]
        problem = hddl.parse_problem(example / entry["problem_file"])
        truth = load_trace(trace_file)
        keys_t, read_t = [], []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            frames = load_frames(video, keyframes=True)
            t1 = time.perf_counter()
            p = perceive_blocksworld(frames, domain, problem)
            t2 = time.perf_counter()
            keys_t.append(t1 - t0)
            read_t.append(t2 - t1)
        exact = [list(s) for s in p.states] == truth.states() and [
            (a.name, list(a.args)) for a in p.actions
        ] == [(s.action, s.args) for s in truth.steps]
        exact_all &= exact and not p.flags
        rows.append((entry["video"].rsplit("/", 1)[0], entry["frames"], len(frames), len(p.actions),
                     statistics.median(keys_t), statistics.median(read_t), exact, p.status.value))
    print(f"{'demonstration':34} {'frames':>6} {'keys':>4} {'acts':>4} {'keyframes s':>11} "
          f"{'reading s':>9}  exact  status")
    for name, frames_n, keys, acts, kt, rt, exact, status in rows:
        print(f"{name:34} {frames_n:6d} {keys:4d} {acts:4d} {kt:11.3f} {rt:9.3f}  {exact!s:5}  {status}")
    total_frames = sum(r[1] for r in rows)
    total_k = sum(r[4] for r in rows)
    total_r = sum(r[5] for r in rows)
    print(f"total: {len(rows)} demonstrations, {total_frames} frames, {sum(r[3] for r in rows)} "
          f"actions; keyframes {total_k:.2f} s, reading {total_r:.2f} s "
          f"({1000 * total_r / max(1, sum(r[2] for r in rows)):.1f} ms per keyframe); "
          f"exact {sum(r[6] for r in rows)}/{len(rows)}")
    return 0 if exact_all else 1


if __name__ == "__main__":
    raise SystemExit(main())
