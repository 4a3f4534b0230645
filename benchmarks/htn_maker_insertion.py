"""What the basic Overcooked demonstrations do not show: task insertion on the learned domain.

    python benchmarks/htn_maker_insertion.py [--max-insertions 4] [--max-nodes 300000]

Learns HTN-Maker's domain from the four basic Overcooked demonstrations (rendered apart, read
from their ``trace.json``, goals from their problem files), then plans every intermediate and
hard problem with task insertion (``hddl.plan(..., insertion=True)``): the fewest actions to
insert besides the learned hierarchy's.  Prints a Markdown table per problem: the verdict, the
inserted actions (or the proven lower bound on them when the node budget ran out, or the proof
that no plan exists within ``--max-insertions``), the plan length and the search expansions.
Every plan is checked by ``hddl.verify(..., insertion=True)``.  Bounded by search expansions,
never the clock: the table is the same on every machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import hddl
from vision2htn.learners.htn_maker import learn_with_report, trace_from_json
from vision2htn.learners.htn_maker.traces import goal_atoms
from vision2htn.render.demos import make_demos

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "overcooked"


def basic_domain(out: Path) -> tuple[hddl.Domain, hddl.TaskAnnotations]:
    """The domain HTN-Maker learns from the basic Overcooked demonstrations."""
    make_demos(EXAMPLE, out=out, counts={"basic": None})
    domain = hddl.parse_domain(EXAMPLE / "domain.pddl")
    tasks = hddl.parse_tasks(EXAMPLE / "tasks.pddl")
    traces = [
        dataclasses.replace(trace_from_json(t), goal=goal_atoms(hddl.parse_problem(
            EXAMPLE / "problems" / "basic" / f"{t.parent.name}.pddl")))
        for t in sorted((out / "basic").glob("*/trace.json"))
    ]
    return learn_with_report(domain, tasks, traces).domain, tasks


def insertion_row(learned: hddl.Domain, tasks: hddl.TaskAnnotations, problem: Path, *,
                  max_insertions: int, max_nodes: int) -> dict[str, object]:
    """One problem planned with task insertion on ``learned`` (see the module documentation)."""
    gp = hddl.goal_problem(learned, problem, tasks=tasks)
    result = hddl.plan(learned, gp, timeout=None, max_nodes=max_nodes, insertion=True,
                       max_insertions=max_insertions)
    row: dict[str, object] = {
        "problem": f"{problem.parent.name}/{problem.stem}",
        "status": result.status.value,
        "inserted": [f"({i.name} {' '.join(i.args)})" for i in result.insertions],
        "length": len(result.plan.steps) if result.plan is not None else None,
        "nodes": result.stats.nodes_expanded,
        "message": result.message,
        "verified": None,
    }
    if result.plan is not None:
        row["verified"] = hddl.verify(learned, gp, result.plan, insertion=True).ok
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-insertions", type=int, default=4)
    ap.add_argument("--max-nodes", type=int, default=300_000)
    args = ap.parse_args(argv)
    t0, c0 = time.time(), time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        learned, tasks = basic_domain(Path(tmp))
    print(f"learned from the 4 basic demonstrations: {len(learned.methods)} methods\n")
    print("| problem | verdict | inserted actions | plan length | expansions | verified |")
    print("|---|---|---|---|---|---|")
    for level in ("intermediate", "hard"):
        for problem in sorted((EXAMPLE / "problems" / level).glob("*.pddl")):
            row = insertion_row(learned, tasks, problem, max_insertions=args.max_insertions,
                                max_nodes=args.max_nodes)
            inserted = ", ".join(row["inserted"]) if row["inserted"] else str(row["message"])  # type: ignore[arg-type]
            print(f"| {row['problem']} | {row['status']} | {inserted} | {row['length'] or '—'} | "
                  f"{row['nodes']:,} | {row['verified'] if row['verified'] is not None else '—'} |",
                  flush=True)
    print(f"\n{time.time() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU, "
          f"load average {os.getloadavg()[0]:.1f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
