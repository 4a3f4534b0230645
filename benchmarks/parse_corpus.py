"""Parse the whole IPC 2020 corpus and print MB/s, total seconds and the slowest files.

Usage::

    python benchmarks/parse_corpus.py [CORPUS_DIR] [--slowest N] [--no-fast] [--repeat-domain]

``CORPUS_DIR`` defaults to ``$HDDL_CORPORA/ipc2020`` (or ../shared/corpora/ipc2020).  Every
``.hddl`` file is read with :func:`hddl.load` once; the time counts reading the file, tokenizing,
parsing and building the AST (spans and comments included), not process start-up or building the
Lark parser (reported apart).  ``--no-fast`` parses the flat problem forms with the grammar too
(to measure the fast path's share).  ``--small`` also times a ~10 KB generated domain (median of
50 runs).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path


def _default_corpus() -> Path:
    env = os.environ.get("HDDL_CORPORA")
    base = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "corpora"
    return base / "ipc2020"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("corpus", nargs="?", type=Path, default=None)
    ap.add_argument("--slowest", type=int, default=10)
    ap.add_argument("--no-fast", action="store_true", help="parse :objects/:init with the grammar too")
    ap.add_argument("--small", action="store_true", help="also time a ~10 KB generated domain")
    args = ap.parse_args(argv)

    from hddl.parsing import core
    from hddl.source import Source

    t0 = time.perf_counter()
    core.lark_parser()
    build = time.perf_counter() - t0

    corpus = args.corpus or _default_corpus()
    # the feature tests keep one plan under a .hddl name (plans/sortof.hddl): not HDDL
    files = sorted(f for f in corpus.rglob("*.hddl") if f.parent.name != "plans")
    if not files:
        print(f"no .hddl files under {corpus}", file=sys.stderr)
        return 2
    times: list[tuple[float, int, Path]] = []
    failed: list[Path] = []
    total_bytes = 0
    start = time.perf_counter()
    cpu_start = time.process_time()
    for f in files:
        t = time.process_time()
        src = Source.from_path(f)
        parsed = core.parse_source(src, use_fast=not args.no_fast)
        dt = time.process_time() - t
        size = f.stat().st_size
        total_bytes += size
        times.append((dt, size, f))
        if parsed.node is None or not parsed.report.ok:
            failed.append(f)
    total = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    mb = total_bytes / 1e6
    print(f"corpus        {corpus}")
    print(f"files         {len(files)} ({len(failed)} with errors)")
    print(f"size          {mb:.1f} MB")
    print(f"total         {total:.1f} s wall, {cpu:.1f} s CPU")
    print(f"throughput    {mb / total:.2f} MB/s wall, {mb / cpu:.2f} MB/s CPU")
    print(f"load average  {os.getloadavg()[0]:.1f} (the machine is shared; CPU time is the fairer figure)")
    print(f"parser build  {build * 1000:.0f} ms (once per process)")
    print(f"fast path     {'off' if args.no_fast else 'on'}")
    print(f"slowest {args.slowest} (CPU seconds):")
    for dt, size, f in sorted(times, key=lambda x: x[0], reverse=True)[: args.slowest]:
        print(f"  {dt:7.2f} s  {size / 1e6:6.2f} MB  {size / 1e6 / dt:5.2f} MB/s  {f.relative_to(corpus)}")
    if args.small:
        _small()
    for f in failed:
        print(f"error: {f}", file=sys.stderr)
    return 0


def _small() -> None:
    """A ~10 KB generated-style domain (tasks, methods with comments, actions), median of 50."""
    from hddl.parsing import core
    from hddl.source import Source

    parts = ["(define (domain gen)\n  (:requirements :hierarchy :typing :negative-preconditions)",
             "  (:types block - object)",
             "  (:predicates (on ?a ?b - block) (clear ?b - block) (holding ?b - block) (hand-empty))"]
    i = 0
    while sum(len(p) for p in parts) < 9500:
        parts.append(f"  ; ROOT TASK: move {i}\n  (:task t{i} :parameters (?a ?b - block))")
        parts.append(
            f"  (:method m{i} ; STRONG: observed\n    :parameters (?a ?b - block)\n    :task (t{i} ?a ?b)\n"
            f"    :precondition (and (clear ?a) (not (on ?a ?b)))\n"
            f"    :ordered-subtasks (and (pick ?a) (stack ?a ?b)))"
        )
        i += 1
    parts.append("  (:action pick :parameters (?a - block) :precondition (and (clear ?a) (hand-empty))"
                 " :effect (and (holding ?a) (not (clear ?a)) (not (hand-empty))))")
    parts.append("  (:action stack :parameters (?a ?b - block) :precondition (and (holding ?a) (clear ?b))"
                 " :effect (and (on ?a ?b) (clear ?a) (hand-empty) (not (holding ?a)) (not (clear ?b))))\n)")
    text = "\n".join(parts)
    runs = []
    for _ in range(50):
        t = time.process_time()
        core.parse_source(Source(text, "gen.hddl"))
        runs.append(time.process_time() - t)
    print(f"small domain  {len(text) / 1000:.1f} KB: median {statistics.median(runs) * 1000:.1f} ms CPU "
          f"(min {min(runs) * 1000:.1f} ms)")


if __name__ == "__main__":
    sys.exit(main())
