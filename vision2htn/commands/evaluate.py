"""``vision2htn evaluate``: evaluate one HDDL domain on PDDL problem sets.

Examples::

    vision2htn evaluate learned.hddl --problems planning_files/blocksworld/pddl_problems
    vision2htn evaluate d.hddl --problems basic=probs/basic --problems hard=probs/h1.pddl \\
        --tasks tasks.pddl --pddl-domain domain.pddl --timeout 30 --jobs 2 -o eval/

Prints a table of every problem (status, time, plan length) and the success rate per set.
With ``-o DIR``: ``DIR/results.jsonl`` (each result as it completes; a rerun reuses them) and
``DIR/evaluation.json``.  Exit status: 0 every counted problem solved, 1 some not (or the
domain is invalid), 2 usage or I/O error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "vision2htn evaluate"
#: the bound of ``--distance`` given without a value
DEFAULT_DISTANCE = 4


def add_common(parser: argparse.ArgumentParser) -> None:
    """Planner options shared with ``evaluate-dir``."""
    parser.add_argument("--roots", choices=("auto", "marked", "top", "all"), default="auto",
                        help="root tasks of the goal-problem wrapper (default: %(default)s)")
    parser.add_argument("--planner", choices=("embedded", "panda"), default="embedded",
                        help="the planner (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=60, metavar="SECONDS",
                        help="time limit per problem (default: %(default)s; 0 with --max-nodes: "
                             "no deadline)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="what --timeout counts: elapsed time (default) or the planner "
                             "process's CPU time (cpu: verdicts that do not depend on the "
                             "machine's load; embedded planner only)")
    parser.add_argument("--max-nodes", type=int, default=None, metavar="N",
                        help="search budget per problem: at most N planner expansions "
                             "(status node-limit); with --timeout 0 every verdict is the same "
                             "on every machine and under any load")
    parser.add_argument("--memory-mb", type=int, default=None, metavar="MIB",
                        help="memory each problem's planner run may add to its worker process, "
                             "in MiB (status memout)")
    parser.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                        help="planner processes at once (default: the CPU count)")
    parser.add_argument("--distance", nargs="?", type=int, const=DEFAULT_DISTANCE, default=None,
                        metavar="K",
                        help="grade each unsolved problem by the fewest inserted actions that "
                        f"solve it (task insertion, up to K; default K: {DEFAULT_DISTANCE})")
    parser.add_argument("--executor", choices=("local", "dask"), default=None,
                        help="where the planner runs go: local processes (default) or a Dask "
                             "cluster (a LocalCluster of --jobs workers, or --scheduler's)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="the Dask scheduler of an existing cluster (implies --executor dask)")
    parser.add_argument("--strict-problems", action="store_true",
                        help="a problem that uses an object it never declares is flawed (default: "
                             "declare it with the type its uses imply, with a warning)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("domain", metavar="DOMAIN", help="the HDDL domain")
    parser.add_argument("--problems", "-p", action="append", required=True, metavar="[LEVEL=]PATH",
                        help="a folder with basic/ intermediate/ hard/ subfolders, or "
                             "LEVEL=FOLDER|FILE (repeatable)")
    parser.add_argument("--tasks", metavar="FILE", help="annotated tasks for the goal problems")
    parser.add_argument("--pddl-domain", metavar="FILE",
                        help="the PDDL domain of the problems (decides which are flawed)")
    parser.add_argument("--plan-invalid", action="store_true",
                        help="plan even when validation finds errors in the domain")
    add_common(parser)
    parser.add_argument("--out", "-o", metavar="DIR", help="write results.jsonl and evaluation.json")
    parser.add_argument("--json", action="store_true", help="print the evaluation as JSON")


def check_limits(args: argparse.Namespace) -> str | None:
    """What is wrong with the numbers of :func:`add_common`'s options (None: nothing)."""
    if args.jobs is not None and args.jobs < 1:
        return "--jobs must be at least 1"
    if args.max_nodes is not None and args.max_nodes < 1:
        return "--max-nodes must be at least 1"
    if args.memory_mb is not None and args.memory_mb < 1:
        return "--memory-mb must be at least 1"
    if args.timeout < 0 or (args.timeout == 0 and args.max_nodes is None):
        return "--timeout must be more than 0 (0, no deadline, only with --max-nodes)"
    if args.max_nodes is not None and args.planner != "embedded":
        return "--max-nodes is the embedded planner's budget; --planner panda has only --timeout"
    if getattr(args, "clock", "wall") != "wall" and args.planner != "embedded":
        return "--clock cpu is for the embedded planner; --planner panda has a wall clock only"
    return None


def problem_sets(values: list[str]) -> str | dict[str, list[str]]:
    """``--problems`` values: one plain folder, or LEVEL=PATH pairs."""
    if len(values) == 1 and "=" not in values[0]:
        return values[0]
    sets: dict[str, list[str]] = {}
    for v in values:
        level, sep, path = v.partition("=")
        if not sep or not level or not path:
            raise ValueError(f"--problems {v!r}: expected LEVEL=PATH when several are given")
        sets.setdefault(level, []).append(path)
    return sets


def run(args: argparse.Namespace) -> int:
    from ..evaluation import EvaluationError, ProblemResult, evaluate

    bad = check_limits(args)
    if bad:
        print(f"{NAME}: {bad}", file=sys.stderr)
        return 2
    try:
        sets = problem_sets(args.problems)
    except ValueError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    for label, p in (("domain", args.domain), ("tasks", args.tasks),
                     ("PDDL domain", args.pddl_domain)):
        if p is not None and not Path(p).is_file():
            print(f"{NAME}: {label} file not found: {p}", file=sys.stderr)
            return 2
    out = Path(args.out) if args.out else None

    def progress(res: ProblemResult) -> None:
        print(f"  {res.level:<12} {res.name:<30} {res.status.value:<14} {res.time:7.2f}s",
              file=sys.stderr, flush=True)

    try:
        ev = evaluate(args.domain, sets, tasks=args.tasks, roots=args.roots, planner=args.planner,
                      timeout=args.timeout, jobs=args.jobs, max_nodes=args.max_nodes,
                      memory_mb=args.memory_mb, strict_problems=args.strict_problems, executor=args.executor,
                      scheduler=args.scheduler,
                      out=(out / "results.jsonl") if out else None,
                      pddl_domain=args.pddl_domain, plan_invalid=args.plan_invalid,
                      on_result=progress, distance=args.distance, clock=args.clock)
    except EvaluationError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    if out is not None:
        ev.write(out / "evaluation.json")
    d = ev.domain
    if args.json:
        print(ev.to_json())
    else:
        print(f"domain {d.name} ({d.file}): {d.n_tasks} tasks, {d.n_methods} methods, "
              f"{d.n_actions} actions, {'valid' if d.valid else f'INVALID ({d.errors} errors)'}")
        if d.unused_actions:
            print("actions used by no method: " + ", ".join(d.unused_actions))
        for x in d.diagnostics:
            if x.severity == "error":
                print(f"  {x}")
        print(ev.table())
    counted = [r for r in ev.results if r.status.counted]
    return 0 if d.valid and all(r.status.value == "solved" for r in counted) else 1
