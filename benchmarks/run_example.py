"""Time the offline main job, ``vision2htn run EXAMPLE`` (goal: at most 2 minutes on 2 cores).

    python benchmarks/run_example.py [examples/blocksworld] [--levels basic] [--runs 3]

Prints the wall time of each stage (demonstrations, learning incl. perception, evaluation,
report) per run, the median of the totals and the success rate per problem set.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from vision2htn.pipeline import run_example

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("example", nargs="?", default=str(ROOT / "examples" / "blocksworld"))
    ap.add_argument("--levels", default="basic")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    totals: list[float] = []
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            result = run_example(args.example, Path(tmp) / "run", levels=args.levels.split(","))
            total = time.perf_counter() - t0
        totals.append(total)
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in result.seconds.items())
        rates = (
            ", ".join(f"{lv} {result.evaluation.success_rate(lv):.0%}"
                      for lv in ("basic", "intermediate", "hard")
                      if result.evaluation.success_rate(lv) is not None)
            if result.evaluation is not None else "no evaluation"
        )
        print(f"run {i + 1}: {total:.1f} s ({stages}); {rates}")
    print(f"median total: {statistics.median(totals):.1f} s over {len(totals)} run(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
