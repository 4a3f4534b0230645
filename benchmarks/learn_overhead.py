"""The learning loop's own overhead per attempt, model latency aside (goal: <= 1 s per attempt
for a 40-frame demonstration).

A Blocksworld demonstration is rendered (``vision2htn.render``), then :func:`vision2htn.learn`
runs against the loopback fake server of the test suite, which answers at once: first a domain
with errors, then the fixed one, so each run has an induction attempt (40 frames, JPEG, base64,
a ~2 MB request) and a repair attempt.  Everything an attempt spends is counted as overhead,
including the HTTP round trip on loopback and the fake server's own JSON decoding, so the
figure is an upper bound.  Frame loading (video decoding, resizing, JPEG encoding) happens once
per run and is reported separately.

Run::

    python benchmarks/learn_overhead.py [--runs 5] [--frames 40]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fake_llm_server import FakeLLMServer, text  # noqa: E402

from vision2htn.learning import LearnStatus, learn  # noqa: E402
from vision2htn.render import render_plan  # noqa: E402
from vision2htn.transport import Transport  # noqa: E402

BW = ROOT / "examples" / "blocksworld"
PLAN = [
    ("unstack", ["C", "B"]),
    ("putdown", ["C"]),
    ("unstack", ["B", "A"]),
    ("stack", ["B", "C"]),
    ("pickup", ["A"]),
    ("stack", ["A", "B"]),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--cache", choices=["off", "read-write"], default="read-write")
    args = ap.parse_args()

    good = (BW / "domain.hddl").read_text()
    broken = good.replace("(:task grab :parameters (?x - block))", "")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        t0 = time.perf_counter()
        demo = render_plan(BW / "domain.pddl", BW / "problems" / "basic" / "reverse-three.pddl", PLAN, tmp / "demo")
        print(f"rendered {demo.video.name}: {demo.frames} frames in {time.perf_counter() - t0:.2f} s")
        attempt_times: list[float] = []
        load_times: list[float] = []
        request_bytes = 0
        with FakeLLMServer() as srv:
            for run in range(args.runs):
                srv.push(text(broken), text(good))
                transport = Transport(
                    cache=tmp / f"cache-{run}.sqlite",
                    cache_mode=args.cache,
                    env={"OPENAI_API_KEY": "sk-benchmark"},
                    base_urls={"openai": srv.base_url()},
                )
                result = learn(
                    [demo.video],
                    BW / "domain.pddl",
                    tasks=BW / "tasks.pddl",
                    example="search_and_rescue",
                    model="openai:gpt-4o",
                    max_frames=args.frames,
                    transport=transport,
                    out_dir=tmp / f"run-{run}",
                )
                transport.close()
                assert result.status is LearnStatus.VALID, result.status
                assert result.frames.count == args.frames, result.frames.count
                load_times.append(result.frames.load_time_s)
                attempt_times.extend(a.wall_time_s for a in result.attempts)
                request_bytes = max(request_bytes, len(srv.requests[-2].body))
        print(f"request with {args.frames} frames: {request_bytes / 1e6:.2f} MB")
        print(
            f"frame loading (once per run): median {statistics.median(load_times):.3f} s, "
            f"max {max(load_times):.3f} s"
        )
        med, worst = statistics.median(attempt_times), max(attempt_times)
        print(
            f"per attempt ({len(attempt_times)} attempts, cache {args.cache}): "
            f"median {med:.3f} s, max {worst:.3f} s (goal <= 1 s)"
        )
        return 0 if worst <= 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
