"""How closely the planner's limits hold: overrun past the deadline, peak memory against the
memory limit, per scenario and phase.

Usage::

    python benchmarks/limits.py [--timeout 5] [--memory-mb 300] [--only NAME] [--out RESULTS.json]

Scenarios (each in a fresh child process, so memory figures are its own; the inputs are built
in the child and parsed *before* the clock starts):

* ``subtasks-8000`` — a method with 8,000 subtasks (the join over 8,000 literals; it took 43 s
  with ``--timeout 5`` before the join order was chosen by a heap);
* ``self-1m`` — a method with 1,000,000 subtasks naming its own task (grounding ran past 180 s);
* ``wide-8x30`` — an 8-parameter action over 30 objects (30^8 bindings) under ``--memory-mb``
  (it grew to 3.4 GB and reported TIMEOUT);
* ``search-po`` — an infinite partial-order search space (the search's own checks);
* ``search-po-memory`` — the same space under ``--memory-mb`` with greedy best-first search
  (its open list grows with every node): the memory budget while searching;
* ``cli-parse-10mb`` — ``hddl plan`` on a generated domain of ``--size-mb`` (default 10) MB with
  ``--timeout``: the command parses under the deadline (it used to parse before the clock
  started, and the parser could not be interrupted);
* ``cli-parse-10mb-memory`` — the same command with ``--memory-mb`` as the process's ceiling:
  ``MEMOUT`` while parsing.

The two ``cli-*`` scenarios run ``hddl.cli.main`` in the child on files written by the parent
(``benchmarks/parse_corpus.py``'s ``generated_domain``); their wall time is the command's, from
the call of ``main`` to the moment the result is written (interpreter start-up not included,
the planner's imports included), beside the command's own ``time_total`` (its clock starts when
``hddl plan`` runs, after those imports; the deadline counts from there),
and their memory figure is the peak of the process over the ceiling (``--memory-mb`` bounds the
process).

For the deadline scenarios the figure is ``overrun = time_total - timeout`` (goal: < 1 s); for
the memory one, ``(peak - start) / limit``: the growth of the child's resident memory from the
start of the call (``hddl.plan``'s ``memory_mb`` is what the run may add to it) to its peak
(``VmHWM`` after resetting it through ``/proc/self/clear_refs``; elsewhere ``getrusage``), over
the limit (goal: <= 1.10).  The machine is shared, so
the overrun includes waiting for the CPU: note the load average printed with the results.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, resource, sys, time
import hddl
name, timeout, memory = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
if name == "subtasks-8000":
    subs = " ".join(f"(a ?x{i % 2})" for i in range(8000))
    d = hddl.parse_domain("(define (domain d) (:predicates (p ?x)) (:task t)"
        f" (:method m :parameters (?x0 ?x1) :task (t) :ordered-subtasks (and {subs}))"
        " (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))")
    p = hddl.parse_problem("(define (problem q) (:domain d) (:objects o0 o1 o2)"
        " (:htn :ordered-subtasks (t)) (:init (p o0) (p o1) (p o2)))")
    kw = {"timeout": timeout}
elif name == "self-1m":
    subs = " ".join("(t)" for _ in range(1_000_000))
    d = hddl.parse_domain("(define (domain d) (:predicates (p)) (:task t)"
        f" (:method m :parameters () :task (t) :ordered-subtasks (and {subs}))"
        " (:method m2 :parameters () :task (t) :ordered-subtasks (a))"
        " (:action a :parameters () :precondition (p) :effect (not (p))))")
    p = hddl.parse_problem("(define (problem q) (:domain d) (:htn :ordered-subtasks (t)) (:init (p)))")
    kw = {"timeout": timeout}
elif name == "wide-8x30":
    ps = " ".join(f"?x{i}" for i in range(8))
    d = hddl.parse_domain(f"(define (domain d) (:predicates (p ?x)) (:task t)"
        f" (:method m :parameters ({ps}) :task (t) :ordered-subtasks (a {ps}))"
        f" (:action a :parameters ({ps}) :precondition () :effect (p ?x0)))")
    objs = " ".join(f"o{i}" for i in range(30))
    p = hddl.parse_problem(f"(define (problem q) (:domain d) (:objects {objs})"
        " (:htn :ordered-subtasks (t)) (:init))")
    kw = {"timeout": 600, "memory_mb": memory}
elif name.startswith("cli-"):
    import contextlib, io
    from hddl.cli import main
    d, p = sys.argv[4], sys.argv[5]
    argv = ["plan", d, p, "--format", "json"]
    argv += (["--memory-mb", str(memory), "--timeout", "600"] if name.endswith("-memory")
             else ["--timeout", str(timeout)])
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        hwm = True
    except OSError:
        hwm = False
    class Stamped(io.StringIO):
        at = 0.0
        def write(self, text):
            self.at = self.at or time.monotonic()
            return super().write(text)
    out = Stamped()
    start = time.monotonic()
    with contextlib.redirect_stdout(out):
        main(argv)
    returned = time.monotonic() - start
    wall = out.at - start
    doc = json.loads(out.getvalue())
    if hwm:
        with open("/proc/self/status") as f:
            peak = next(int(l.split()[1]) / 1024 for l in f if l.startswith("VmHWM:"))
    else:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"status": doc["status"], "message": doc["message"], "wall": wall,
                      "returned": returned, "command": doc["stats"]["time_total"],
                      "time_ground": doc["stats"]["time_ground"],
                      "peak_mb": peak, "start_mb": 0.0}))
    sys.exit(0)
else:  # search-po, search-po-memory
    fix = hddl.__file__.rsplit("/hddl/", 1)[0] + "/tests/fixtures/planner/"
    d = hddl.parse_domain(fix + "infinite-po-domain.hddl")
    p = hddl.parse_problem(fix + "infinite-po.hddl")
    kw = ({"timeout": timeout} if name == "search-po" else
          {"timeout": 600, "memory_mb": memory, "search": "gbfs"})
from hddl.planner.limits import resident_mb
base = resident_mb()
try:  # Linux: reset the peak, so it is this call's (not the imports')
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    hwm = True
except OSError:
    hwm = False
start = time.monotonic()
r = hddl.plan(d, p, **kw)
wall = time.monotonic() - start
if hwm:
    with open("/proc/self/status") as f:
        peak = next(int(l.split()[1]) / 1024 for l in f if l.startswith("VmHWM:"))
else:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"status": r.status.value, "message": r.message, "wall": wall,
                  "time_ground": r.stats.time_ground, "peak_mb": peak, "start_mb": base}))
"""

SCENARIOS = ("subtasks-8000", "self-1m", "wide-8x30", "search-po", "search-po-memory",
             "cli-parse-10mb", "cli-parse-10mb-memory")
MEMORY_SCENARIOS = ("wide-8x30", "search-po-memory", "cli-parse-10mb-memory")


def run(name: str, timeout: float, memory_mb: float, files: tuple[str, str] = ("", "")) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, name, str(timeout), str(memory_mb), *files],
        capture_output=True, text=True, timeout=900, check=False, cwd=ROOT,
    )
    if proc.returncode != 0:
        return {"scenario": name, "status": "crashed", "message": proc.stderr.strip()[-300:]}
    row: dict[str, Any] = {"scenario": name, **json.loads(proc.stdout.strip().splitlines()[-1])}
    if name in MEMORY_SCENARIOS:
        row["limit"] = f"{memory_mb:g} MiB"
        what = "peak/limit" if name.startswith("cli-") else "growth/limit"
        row["figure"] = f"{what} {(row['peak_mb'] - row['start_mb']) / memory_mb:.3f}"
    else:
        row["limit"] = f"{timeout:g} s"
        row["figure"] = f"overrun {row['wall'] - timeout:+.2f} s"
        if "command" in row:
            # the command's own clock starts when `hddl plan` runs, after main() has imported
            # the planner; `wall` counts from the call of main()
            row["figure"] = (f"overrun {row['command'] - timeout:+.2f} s on the command's clock, "
                             f"{row['wall'] - timeout:+.2f} s from main()")
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=5.0)
    ap.add_argument("--memory-mb", type=float, default=300.0)
    ap.add_argument("--only", default=None)
    ap.add_argument("--size-mb", type=float, default=10.0, help="the cli-* scenarios' domain (MB)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    names = [n for n in SCENARIOS if args.only in (None, n)]
    with tempfile.TemporaryDirectory(prefix="hddl-limits-") as tmp:
        files = ("", "")
        if any(n.startswith("cli-") for n in names):
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from parse_corpus import generated_domain

            d, p = Path(tmp) / "domain.hddl", Path(tmp) / "problem.hddl"
            d.write_text(generated_domain(int(args.size_mb * 1e6)), encoding="utf-8")
            p.write_text("(define (problem q) (:domain gen) (:objects a b c - block)"
                         " (:htn :ordered-subtasks (t0 a b)) (:init (on a c) (clear a)))\n",
                         encoding="utf-8")
            files = (str(d), str(p))
        rows = [run(n, args.timeout, args.memory_mb, files) for n in names]
    load = os.getloadavg() if hasattr(os, "getloadavg") else (0.0, 0.0, 0.0)
    print("| scenario | limit | status | wall (s) | grounding (s) | peak MiB | figure |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r.get('limit', '')} | {r['status']} | {r.get('wall', 0):.2f} | "
              f"{r.get('time_ground', 0):.2f} | {r.get('peak_mb', 0):.0f} | {r.get('figure', r.get('message', ''))} |")
    print(f"\nload average: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    if args.out:
        out = Path(args.out)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.")
        with os.fdopen(fd, "w") as fh:
            json.dump({"rows": rows, "load": load}, fh, indent=1)
        os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
