"""Plan lengths of HTN-Maker's learned domains against the reference domains, per problem.

    python benchmarks/htn_maker_plan_lengths.py [--search auto] [--max-nodes 2000000]

For each example (Blocksworld from its basic demonstrations, Overcooked from all its 11
demonstrations — every problem of every level, as in the main job — and from the basic ones
alone), learns from the demonstrations' ``trace.json``
(goals from their problem files), plans every problem of every level with the learned and with
the reference domain (``examples/*/domain.hddl``) and prints a Markdown table: status, plan
length, the reference's length and their ratio, and the time to learn and to plan.  Plans are
bounded by ``--max-nodes`` search expansions and no deadline, so the portfolio shares
expansions and the plan lengths are the same on every run (``--max-nodes 0``: a 60 s deadline
instead, whichever member finishes first).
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
from vision2htn.learners.htn_maker import Trace, learn_with_report, trace_from_json
from vision2htn.learners.htn_maker.traces import goal_atoms
from vision2htn.render.demos import LEVELS, make_demos

ROOT = Path(__file__).resolve().parent.parent


def _traces(example: Path, levels: tuple[str, ...]) -> list[Trace]:
    demos = example / "demos"
    wanted = [(lv, p.stem) for lv in levels for p in sorted((example / "problems" / lv).glob("*.pddl"))]
    if all((demos / lv / name / "trace.json").is_file() for lv, name in wanted):
        return _read(example, demos, levels)
    # every problem demonstrated, as in the main job (rendered apart: the example's own demos
    # folder, which other benchmarks read, is left as it is)
    with tempfile.TemporaryDirectory(prefix="plan-lengths-") as tmp:
        make_demos(example, out=tmp, counts={lv: (None if lv in levels else 0) for lv in LEVELS})
        return _read(example, Path(tmp), levels)


def _read(example: Path, demos: Path, levels: tuple[str, ...]) -> list[Trace]:
    out: list[Trace] = []
    for level in levels:
        for t in sorted((demos / level).glob("*/trace.json")):
            problem = example / "problems" / level / f"{t.parent.name}.pddl"
            out.append(dataclasses.replace(trace_from_json(t), goal=goal_atoms(hddl.parse_problem(problem))))
    return out


def _plan(domain: hddl.Domain, tasks: hddl.TaskAnnotations, problem: Path, search: str,
          max_nodes: int) -> tuple[str, int | None, float]:
    gp = hddl.goal_problem(domain, problem, tasks=tasks)
    t0 = time.perf_counter()
    if max_nodes > 0:
        r = hddl.plan(domain, gp, timeout=None, max_nodes=max_nodes, search=search)
    else:
        r = hddl.plan(domain, gp, timeout=60, search=search)
    secs = time.perf_counter() - t0
    if r.plan is not None and not hddl.verify(domain, gp, r.plan).ok:
        return "INVALID", None, secs
    return r.status.value, (len(r.plan.steps) if r.plan is not None else None), secs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--search", default="auto")
    ap.add_argument("--max-nodes", type=int, default=2_000_000,
                    help="search expansions per plan (0: a 60 s deadline instead)")
    args = ap.parse_args()
    runs = [("blocksworld", ("basic",)), ("overcooked", ("basic", "intermediate", "hard")), ("overcooked", ("basic",))]
    for name, levels in runs:
        example = ROOT / "examples" / name
        domain = hddl.parse_domain(example / "domain.pddl")
        tasks = hddl.parse_tasks(example / "tasks.pddl")
        reference = hddl.parse_domain(example / "domain.hddl")
        traces = _traces(example, levels)
        t0 = time.perf_counter()
        report = learn_with_report(domain, tasks, traces)
        learn_s = time.perf_counter() - t0
        print(f"\n### {name}, learned from {len(traces)} demonstration(s) ({', '.join(levels)})\n")
        print(f"{report.candidates} candidate segments, {report.merged} methods after merging, "
              f"{report.kept} kept after pruning + {len(report.domain.methods) - report.kept} base "
              f"= {len(report.domain.methods)} methods (reference: {len(reference.methods)}); "
              f"learning {learn_s:.1f} s; unsound replays: {len(report.unsound)}\n")
        print("| problem | learned | plan | reference plan | ratio | plan time |")
        print("|---|---|---|---|---|---|")
        for problem in sorted((example / "problems").glob("*/*.pddl"), key=lambda p: (("basic", "intermediate", "hard").index(p.parent.name), p.stem)):
            status, length, secs = _plan(report.domain, tasks, problem, args.search, args.max_nodes)
            _, ref_len, _ = _plan(reference, tasks, problem, args.search, args.max_nodes)
            ratio = f"{length / ref_len:.2f}" if length is not None and ref_len else "–"
            print(f"| {problem.parent.name}/{problem.stem} | {status} | {length if length is not None else '–'} | {ref_len} | {ratio} | {secs:.1f} s |")
    print(f"\nload average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
