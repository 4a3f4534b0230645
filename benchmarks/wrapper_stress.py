"""Stress cases for the achieve-goals wrapper: Blocksworld sample domains with 5, 6 and 8 root
tasks, on problems of 8 and more blocks (issue 18, part 3).

Usage::

    python benchmarks/wrapper_stress.py [--timeout 60] [--seed 18] [--roots 5,6,8]
                                        [--only TEXT] [--jobs 1] [--out RESULTS.json [--resume]]

The study's wrapper problems that timed out had noTask domains with four root tasks; this
benchmark builds harder ones deterministically from ``$HDDL_CORPORA/vision2htn``:

*domains*: each Blocksworld domain of ``outputs-sample`` with ``k`` root tasks (``--roots``).
The domain's own root tasks (``hddl.roots.root_tasks(domain)``) come first, then its other
compound tasks in a seeded order, each marked ``; ROOT TASK``; when the domain has fewer than
``k`` tasks, seeded *sequence* roots fill up: a new task ``root_seq<i>_<a>_<b>`` with the
parameters of task ``a`` and one method that does ``a`` and then ``b`` (``b``'s arguments
drawn from ``a``'s parameters).  The wrapper is then built by ``hddl.goals.build_goal_problem``
as for any noTask domain, over exactly those ``k`` roots.

With ``--sequences-only`` no other task is promoted and the sequence roots are built from the
domain's own roots only, so the roots reach about what the original two reach: the proofs of
unsolvability of the original wrapper problems, with many roots.

*problems*: the four hard problems (8 blocks) and, per seed, a random 8-block and a random
10-block problem (random towers in ``:init`` and a random complete tower configuration as the
``:goal``).

Each case runs ``hddl.plan`` in a child process with a hard wall-clock limit (``--timeout`` +
30 s) and every plan is verified with ``hddl.verify``.  The goal of issue 18 is that every case
is decided (solved or proven unsolvable) within 10 s.  The output is a Markdown table (status,
the planner's time ``PlanStats.time_total`` and the grounding's part of it, the CPU time of the
``hddl.plan`` call -- on a shared machine the honest figure --, expansions, which search
decided) and a summary.
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _study import study_corpus

from hddl.ast import Domain, Method, Parameter, Problem, Subtask, Task, TaskNetwork, Var

ROOT_COMMENT = "ROOT TASK (wrapper stress variant)"
GOAL_SECONDS = 10.0


# ------------------------------------------------------------------------------------------
# the cases


def stress_domain(domain: Domain, k: int, seed: int, *, promote: bool = True) -> Domain:
    """``domain`` with exactly ``k`` marked root tasks (see the module docstring); with
    ``promote=False`` the domain's other tasks stay as they are and only sequence roots are
    added (built from the domain's own roots, so what the roots can reach stays close to
    the original's: proofs of unsolvability with many roots).

    >>> from hddl.ast import Domain, Task, Parameter
    >>> d = Domain("d", tasks=(Task("root_a", (Parameter("?x"),)), Task("b", (Parameter("?y"),))))
    >>> from hddl.roots import root_tasks
    >>> [t.name for t in root_tasks(stress_domain(d, 3, 1))]
    ['root_a', 'b', 'root_seq1_b_root_a']
    """
    from hddl.ast import key
    from hddl.roots import root_tasks

    rng = random.Random(f"{seed}:{domain.name}:{k}")
    own = [t.name for t in root_tasks(domain)]
    if len(own) > k:
        raise ValueError(f"the domain {domain.name} has {len(own)} root tasks, more than {k}")
    others = [t.name for t in domain.tasks if t.name not in own] if promote else []
    rng.shuffle(others)
    chosen = (own + others)[:k]
    keep = {key(n) for n in chosen}
    tasks: list[Task] = []
    for t in domain.tasks:
        if key(t.name) in keep and not t.is_marked_root:
            t = replace(t, comments=(*t.comments, ROOT_COMMENT))
        tasks.append(t)
    methods = list(domain.methods)
    by_name = {t.name: t for t in domain.tasks}
    pool = [t.name for t in domain.tasks] if promote else list(own)
    i = 0
    while len(chosen) < k:
        i += 1
        a, b = rng.sample(pool, 2) if len(pool) > 1 else (pool[0], pool[0])
        ta, tb = by_name[a], by_name[b]
        params = tuple(Parameter(f"?p{j}", p.type) for j, p in enumerate(ta.parameters))
        b_args = tuple(Var(rng.choice(params).name) for _ in tb.parameters) if params else ()
        name = f"root_seq{i}_{a}_{b}"
        tasks.append(Task(name, params, comments=(ROOT_COMMENT,)))
        methods.append(Method(
            f"m-{name}", params, name, tuple(Var(p.name) for p in params),
            TaskNetwork((Subtask(a, tuple(Var(p.name) for p in params)), Subtask(b, b_args)), ordered=True),
        ))
        chosen.append(name)
    out = replace(domain, tasks=tuple(tasks), methods=tuple(methods))
    got = [t.name for t in root_tasks(out)]
    assert got == [t.name for t in out.tasks if t.name in set(chosen)] and len(got) == k, got
    return out


def _towers(blocks: list[str], rng: random.Random) -> list[list[str]]:
    order = list(blocks)
    rng.shuffle(order)
    cuts = sorted(rng.sample(range(1, len(order)), rng.randint(0, min(4, len(order) - 1))))
    out: list[list[str]] = []
    last = 0
    for c in [*cuts, len(order)]:
        out.append(order[last:c])  # bottom first
        last = c
    return out


def _facts(towers: list[list[str]]) -> list[str]:
    facts: list[str] = []
    for tw in towers:
        facts.append(f"(on-table {tw[0]})")
        facts.extend(f"(on {up} {down})" for down, up in itertools.pairwise(tw))
        facts.append(f"(clear {tw[-1]})")
    return facts


def random_problem(n: int, seed: int, name: str, domain_name: str = "Blocks4") -> str:
    """PDDL text of a random ``n``-block problem: random towers, a random complete goal."""
    rng = random.Random(f"{seed}:{name}:{n}")
    blocks = [chr(ord("A") + i) for i in range(n)]
    init = _facts(_towers(blocks, rng))
    goal = _facts(_towers(blocks, rng))
    return (
        f"(define (problem {name}) (:domain {domain_name})\n  (:objects {' '.join(blocks)} - block)\n"
        f"  (:init (hand-empty) {' '.join(init)})\n  (:goal (and {' '.join(goal)})))\n"
    )


def problems(corpus: Path, seed: int) -> list[tuple[str, str]]:
    """(name, PDDL text) of the stress problems: the hard set and the seeded random ones."""
    hard = corpus / "planning_files" / "blocksworld" / "pddl_problems" / "hard"
    out = [(f"hard/{p.stem}", p.read_text(encoding="utf-8")) for p in sorted(hard.glob("*.pddl"))]
    out.append((f"random8-s{seed}", random_problem(8, seed, f"random8-s{seed}")))
    out.append((f"random10-s{seed}", random_problem(10, seed, f"random10-s{seed}")))
    return out


def jobs(corpus: Path, seed: int, ks: list[int], only: str | None, promote: bool = True) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for domain_file in sorted((corpus / "outputs-sample").glob("blocksworld_*.hddl")):
        for k in ks:
            for name, _ in problems(corpus, seed):
                job = {"domain": str(domain_file), "roots": k, "problem": name, "seed": seed,
                       "promote": promote}
                if only is None or only in _label(job):
                    out.append(job)
    return out


def _label(job: dict[str, Any]) -> str:
    return f"{Path(job['domain']).stem} k={job['roots']} {job['problem']}"


def build(job: dict[str, Any]) -> tuple[Domain, Problem]:
    """The wrapper domain and problem of a job."""
    import hddl
    from hddl.goals import build_goal_problem

    corpus = study_corpus()
    domain = stress_domain(hddl.parse_domain(job["domain"]), int(job["roots"]), int(job["seed"]),
                           promote=bool(job.get("promote", True)))
    text = dict(problems(corpus, int(job["seed"])))[job["problem"]]
    built = build_goal_problem(domain, hddl.parse_problem(text))
    return built.domain, built.problem


# ------------------------------------------------------------------------------------------
# running


def run_one(job: dict[str, Any], timeout: float) -> dict[str, Any]:
    import hddl

    row: dict[str, Any] = {**job, "status": "", "time": None, "nodes": None, "length": None,
                           "verified": None, "search": "", "message": ""}
    domain, problem = build(job)
    cpu = time.process_time()
    result = hddl.plan(domain, problem, timeout=timeout)
    row.update(status=result.status.value, time=result.stats.time_total, nodes=result.stats.nodes_expanded,
               search=result.stats.search, message=result.message, cpu=time.process_time() - cpu,
               ground=result.stats.time_ground)
    if result.plan is not None:
        row["length"] = len(result.plan)
        report = hddl.verify(domain, problem, result.plan)
        row["verified"] = report.ok
        if not report.ok:
            row["message"] = report.to_text(min_severity=hddl.Severity.ERROR, summary=False).splitlines()[0]
    return row


def _run_child(job: dict[str, Any], timeout: float) -> dict[str, Any]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job), "--timeout", str(timeout)]
    t0 = time.perf_counter()
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 30, check=False)
    except subprocess.TimeoutExpired:
        return {**job, "status": "timeout", "time": time.perf_counter() - t0, "message": "killed (wall clock)"}
    lines = [x for x in out.stdout.splitlines() if x.startswith("{")]
    if out.returncode != 0 or not lines:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {**job, "status": "error", "time": time.perf_counter() - t0, "message": tail}
    row: dict[str, Any] = json.loads(lines[-1])
    return row


def table(rows: list[dict[str, Any]]) -> str:
    out = ["| domain | roots | problem | status | time (s) | of it grounding | CPU (s) | expansions | decided by "
           "| plan length | verified |",
           "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | --- | ---: | --- |"]
    for r in sorted(rows, key=lambda r: (Path(r["domain"]).stem, r["roots"], r["problem"])):
        t = "-" if r.get("time") is None else f"{float(r['time']):.2f}"
        v = "-" if r.get("verified") is None else ("yes" if r["verified"] else "NO")
        g = "-" if r.get("ground") is None else f"{float(r['ground']):.2f}"
        c = "-" if r.get("cpu") is None else f"{float(r['cpu']):.2f}"
        out.append(f"| {Path(r['domain']).stem} | {r['roots']} | {r['problem']} | {r['status']} | {t} | {g} | {c} | "
                   f"{r.get('nodes') if r.get('nodes') is not None else '-'} | {r.get('search') or '-'} | "
                   f"{r.get('length') if r.get('length') is not None else '-'} | {v} |")
    return "\n".join(out)


def summary(rows: list[dict[str, Any]]) -> str:
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    decided = [r for r in rows if r["status"] in ("solved", "unsolvable")]
    times = [float(r["time"]) for r in decided if r.get("time") is not None]
    within = [t for t in times if t <= GOAL_SECONDS]
    lines = [f"{len(rows)} cases: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())),
             f"decided within {GOAL_SECONDS:.0f} s: {len(within)} of {len(rows)}",
             f"plans verified: {sum(1 for r in rows if r.get('verified'))} of "
             f"{sum(1 for r in rows if r.get('verified') is not None)}"]
    if times:
        lines.append(f"time of decided cases: median {statistics.median(times):.2f} s, max {max(times):.2f} s")
    cpus = [float(r["cpu"]) for r in decided if r.get("cpu") is not None]
    if cpus:
        lines.append(f"CPU time of decided cases: median {statistics.median(cpus):.2f} s, max {max(cpus):.2f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--roots", default="5,6,8", help="comma-separated numbers of root tasks")
    ap.add_argument("--only", help="run only the cases whose 'DOMAIN k=K PROBLEM' contains this text")
    ap.add_argument("--sequences-only", action="store_true",
                    help="add only sequence roots of the domain's own roots (no other task promoted)")
    ap.add_argument("--jobs", type=int, default=1, help="cases run at the same time")
    ap.add_argument("--out", type=Path, help="keep the rows in this JSON file (atomic rewrites)")
    ap.add_argument("--resume", action="store_true", help="skip the rows already in --out")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(run_one(json.loads(args.worker), args.timeout)))
        return 0
    corpus = study_corpus()
    if not (corpus / "outputs-sample").is_dir():
        print(f"no study corpus at {corpus} (set HDDL_CORPORA)", file=sys.stderr)
        return 2
    todo = jobs(corpus, args.seed, [int(x) for x in args.roots.split(",")], args.only,
                promote=not args.sequences_only)
    rows: list[dict[str, Any]] = []
    if args.resume and args.out is not None and args.out.is_file():
        rows = json.loads(args.out.read_text(encoding="utf-8"))
    done = {_label(r) for r in rows}
    todo = [j for j in todo if _label(j) not in done]
    from concurrent.futures import ThreadPoolExecutor

    from hddl.files import atomic_write_text

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for job, row in zip(todo, pool.map(lambda j: _run_child(j, args.timeout), todo), strict=True):
            rows.append(row)
            t = row.get("time")
            print(f"{_label(job)}: {row['status']} {t if t is None else round(float(t), 2)} s "
                  f"nodes={row.get('nodes')} by={row.get('search')} verified={row.get('verified')}",
                  file=sys.stderr, flush=True)
            if args.out is not None:
                atomic_write_text(args.out, json.dumps(rows, indent=1))
    print(table(rows))
    print()
    print(summary(rows))
    return 1 if any(r.get("verified") is False for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
