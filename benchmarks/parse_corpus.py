"""Parse the whole IPC 2020 corpus and print MB/s, total seconds and the slowest files.

Usage::

    python benchmarks/parse_corpus.py [CORPUS_DIR] [--slowest N] [--no-fast] [--repeat-domain]

``CORPUS_DIR`` defaults to ``$HDDL_CORPORA/ipc2020`` (or ../shared/corpora/ipc2020).  Every
``.hddl`` file is read with :func:`hddl.load` once; the time counts reading the file, tokenizing,
parsing and building the AST (spans and comments included), not process start-up or building the
Lark parser (reported apart).  ``--no-fast`` parses the flat problem forms with the grammar too
(to measure the fast path's share), ``--lark-driver`` runs Lark's own LALR driver instead of
``hddl.parsing.driver``.  ``--small`` also times a ~10 KB generated domain (median of 50 runs).
``--big 1,2,5,10`` generates domains of those sizes in MB (tasks, methods with preconditions,
subtasks and orderings, comments) and checks each in a fresh process — parse and
``hddl.validate``, as ``hddl check`` does — printing CPU seconds and the peak RSS, to show that
time and memory grow linearly.  ``--startup 5`` builds the parser in that many fresh processes
(with the per-user parser cache, after one run that fills it) and prints the median.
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
    ap.add_argument("--lark-driver", action="store_true", help="run Lark's LALR driver, not hddl's")
    ap.add_argument("--big", default="", help="comma-separated sizes in MB of generated domains to check")
    ap.add_argument("--startup", type=int, default=0, help="fresh processes that build the parser")
    ap.add_argument("--skip-corpus", action="store_true", help="only --small/--big/--startup")
    args = ap.parse_args(argv)
    if args.startup:
        _startup(args.startup)
    if args.big:
        _big([float(x) for x in args.big.split(",") if x.strip()])
    if args.skip_corpus:
        if args.small:
            _small()
        return 0

    from hddl.parsing import core
    from hddl.source import Source

    t0 = time.perf_counter()
    core.parser()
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
        parsed = core.parse_source(src, use_fast=not args.no_fast, use_driver=not args.lark_driver)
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
    print(f"fast path     {'off' if args.no_fast else 'on'}; driver {'Lark' if args.lark_driver else 'hddl'}")
    print(f"slowest {args.slowest} (CPU seconds):")
    for dt, size, f in sorted(times, key=lambda x: x[0], reverse=True)[: args.slowest]:
        print(f"  {dt:7.2f} s  {size / 1e6:6.2f} MB  {size / 1e6 / dt:5.2f} MB/s  {f.relative_to(corpus)}")
    if args.small:
        _small()
    for f in failed:
        print(f"error: {f}", file=sys.stderr)
    return 0


def generated_domain(target: int) -> str:
    """A domain of about ``target`` bytes: per round a root task, a method with a precondition,
    named subtasks and an ordering, a base-case method, comments; two actions at the end."""
    parts = ["(define (domain gen)\n  (:requirements :hierarchy :typing :negative-preconditions :equality"
             " :method-preconditions)",
             "  (:types block - object)",
             "  (:predicates (on ?a ?b - block) (clear ?b - block) (holding ?b - block) (hand-empty))"]
    size = sum(len(p) + 1 for p in parts)
    i = 0
    while size < target:
        for c in (
            f"  ; ROOT TASK: move {i}\n  (:task t{i} :parameters (?a ?b - block))",
            f"  (:method m{i} ; STRONG: observed\n    :parameters (?a ?b ?c - block)\n    :task (t{i} ?a ?b)\n"
            f"    :precondition (and (clear ?a) (not (on ?a ?b)) (not (= ?a ?b)) (on ?a ?c))\n"
            f"    :subtasks (and (s1 (pick ?a ?c)) (s2 (stack ?a ?b)))\n    :ordering (and (< s1 s2)))",
            f"  (:method m{i}-done\n    :parameters (?a ?b - block)\n    :task (t{i} ?a ?b)\n"
            f"    :precondition (on ?a ?b)\n    :ordered-subtasks ())",
        ):
            parts.append(c)
            size += len(c) + 1
        i += 1
    parts.append("  (:action pick :parameters (?a ?c - block) :precondition (and (clear ?a) (hand-empty) (on ?a ?c))"
                 " :effect (and (holding ?a) (clear ?c) (not (on ?a ?c)) (not (clear ?a)) (not (hand-empty))))")
    parts.append("  (:action stack :parameters (?a ?b - block) :precondition (and (holding ?a) (clear ?b))"
                 " :effect (and (on ?a ?b) (clear ?a) (hand-empty) (not (holding ?a)) (not (clear ?b))))\n)")
    return "\n".join(parts) + "\n"


_CHECK = """
import resource, sys, time
t0 = time.process_time()
import hddl
from hddl.parsing import core
core.parser()
t1 = time.process_time()
parsed = hddl.load(sys.argv[1])
t2 = time.process_time()
report = hddl.validate(parsed.node)
t3 = time.process_time()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"{t2 - t1:.2f} {t3 - t2:.2f} {rss / 1024:.0f} {len(report.errors)} {len(parsed.report.errors)}")
"""


def _big(sizes: list[float]) -> None:
    """Check generated domains of the given sizes, each in a fresh process."""
    import subprocess
    import tempfile

    print("| domain | parse (CPU) | validate (CPU) | parse + validate | MB/s | peak RSS |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory() as tmp:
        for mb in sizes:
            path = Path(tmp) / f"gen-{mb:g}MB.hddl"
            text = generated_domain(int(mb * 1e6))
            path.write_text(text, encoding="utf-8")
            out = subprocess.run(
                [sys.executable, "-c", _CHECK, str(path)], capture_output=True, text=True, timeout=3600, check=True
            ).stdout.split()
            parse_s, val_s, rss, errors, syntax = float(out[0]), float(out[1]), out[2], out[3], out[4]
            assert errors == "0" and syntax == "0", out
            size = len(text.encode()) / 1e6
            print(f"| {size:.1f} MB | {parse_s:.2f} s | {val_s:.2f} s | {parse_s + val_s:.2f} s | "
                  f"{size / (parse_s + val_s):.2f} | {rss} MB |")


def _startup(runs: int) -> None:
    """Median time to make the process-wide parser (its tables read from the cache, or built)
    in a fresh process."""
    import subprocess

    code = ("import time; from hddl.parsing import core; t = time.perf_counter(); p = core.parser(); "
            "print(time.perf_counter() - t, p.origin)")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)  # fills it
    got = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=120)
        secs, origin = out.stdout.split()
        got.append((float(secs), origin))
    times = sorted(t for t, _ in got)
    print(f"parser start  median {statistics.median(times) * 1000:.1f} ms over {runs} fresh processes "
          f"(min {times[0] * 1000:.1f}, max {times[-1] * 1000:.1f}; {sorted({o for _, o in got})})")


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
