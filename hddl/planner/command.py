"""``hddl plan DOMAIN PROBLEM``: solve a problem with the embedded planner.

One deadline (``--timeout``) and one memory ceiling (``--memory-mb``) hold for the whole
command: reading and parsing the files, building the goal problem, grounding and search (a
limit hit while reading is ``timeout while parsing`` and the like, exit 1).

Prints the plan in the IPC 2020 format (``--format ipc``, the default) or a JSON document with
the status, the plan, its IPC text and the statistics (``--format json``).  The status line and
statistics go to stderr in IPC mode.  Exit status: 0 solved, 1 not solved (unsolvable, timeout,
memory limit), 2 bad input (unreadable file, syntax error, a problem the planner cannot ground).

``--insert [K]`` plans with task insertion (the fewest inserted actions, at most K); the
inserted steps are the plan's steps outside the decomposition, listed on stderr (and under
``insertions`` in JSON).

A PDDL problem (no ``:htn``) is turned into its goal problem as :func:`hddl.goal_problem` does:
with ``--tasks`` the annotated tasks map the goal to tasks, without it the ``achieve-goals``
wrapper is added.

Example::

    hddl plan domain.hddl p01.hddl --timeout 60 > p01.plan
    hddl plan domain.hddl p01.hddl --timeout 60 --clock cpu   # 60 s of CPU time, load or not
    hddl plan domain.hddl p01.hddl --insert 3
    hddl plan examples/blocksworld/domain.hddl examples/blocksworld/problems/basic/reverse-three.pddl \
        --tasks examples/blocksworld/tasks.pddl
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ..ast import Domain, Plan, Problem
from ..diagnostics import ParseError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("domain", metavar="DOMAIN", help="HDDL domain file")
    parser.add_argument(
        "problem",
        metavar="PROBLEM",
        help="HDDL problem file, or a PDDL problem (no :htn): its goal problem is built as "
        "hddl.goal_problem does, from --tasks or with the achieve-goals wrapper",
    )
    parser.add_argument(
        "--tasks", metavar="TASKS", default=None,
        help="annotated tasks (HTN-Maker format) that map the PDDL problem's goal to tasks",
    )
    parser.add_argument(
        "--planner", choices=("embedded", "panda"), default="embedded",
        help="the embedded planner (default) or the PANDA chain (pandaPIparser, pandaPIgrounder, pandaPIengine)",
    )
    parser.add_argument(
        "--timeout", type=float, default=60.0,
        help="seconds for the whole command: reading and parsing the files, building the goal "
        "problem, grounding and search (default 60)"
    )
    parser.add_argument(
        "--clock", choices=("wall", "cpu"), default="wall",
        help="what --timeout counts: elapsed time (wall, the default) or this process's CPU time "
        "(cpu: the verdict does not depend on the machine's load; embedded planner only)",
    )
    parser.add_argument(
        "--format", choices=("ipc", "json"), default="ipc", help="output format (default ipc)"
    )
    parser.add_argument(
        "--search",
        choices=("auto", "dfs", "gbfs", "gbfs-rc", "tabled", "orbit"),
        default="auto",
        help="search strategy (default auto: depth-first, greedy best-first (two heuristics: state-aware and relaxed composition, gbfs-rc) and, on total order, tabled and orbit search, interleaved)",
    )
    parser.add_argument(
        "--memory-mb", type=float, default=None,
        help="resident memory limit of this process in MiB, checked in every phase (MEMOUT); "
        "hddl.plan's memory_mb is then what the run may add to the memory in use before it",
    )
    parser.add_argument(
        "--max-nodes", type=int, default=None, metavar="N",
        help="stop after N search expansions (status node-limit, exit 1); with --timeout 0 "
        "meaning no deadline, the run is the same on every machine",
    )
    parser.add_argument(
        "-o", "--output", default=None, help="write the plan to this file instead of stdout"
    )
    parser.add_argument(
        "--insert",
        metavar="K",
        nargs="?",
        type=int,
        const=-1,
        default=None,
        help="task insertion: actions may be inserted besides the hierarchy's; the plan inserts "
        "the fewest (at most K; no K: no bound) and stderr lists them",
    )


def _budget(ceiling_mb: float | None) -> float | None:
    """The memory budget (what a phase may add) for a ceiling on this process's resident
    memory (``--memory-mb``: the process is the user's unit, as in the IPC): asked before the
    files are read, for reading them, and again after, for grounding and search."""
    if ceiling_mb is None:
        return None
    from .limits import resident_mb

    return max(0.0, ceiling_mb - resident_mb())


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """A JSON-ready view of a plan."""
    return {
        "steps": [{"id": s.id, "name": s.name, "args": list(s.args)} for s in plan.steps],
        "roots": list(plan.roots),
        "decompositions": [
            {
                "id": d.id,
                "task": d.task,
                "args": list(d.args),
                "method": d.method,
                "children": list(d.children),
            }
            for d in plan.decompositions
        ],
    }


def _read(path: str, kind: str) -> Domain | Problem | str:
    """The parsed file, or an error message (file, line, column and what was expected)."""
    from ..parsing import parse_domain, parse_problem

    p = Path(path)
    if not p.is_file():
        return f"hddl plan: {path}: no such file"
    try:
        node: Domain | Problem = parse_domain(p) if kind == "domain" else parse_problem(p)
    except ParseError as exc:
        return f"{exc}\nhddl plan: {path}: cannot read the {kind}"
    except (OSError, UnicodeDecodeError) as exc:
        return f"hddl plan: {path}: cannot read: {exc}"
    return node


def run(args: argparse.Namespace) -> int:
    from ..runtime import Stop, under_limits
    from ..writer import write_plan
    from . import PlanStatus, plan
    from .limits import INF, Limits, clock_named
    from .result import PlanResult, PlanStats, stopped_while

    if args.planner == "panda" and args.clock != "wall":
        print("hddl plan: error: --clock cpu is for the embedded planner (PANDA's chain is "
              "limited in wall time)", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    # one deadline for the whole command, on the clock chosen: reading, parsing and building
    # the goal problem count against --timeout as grounding and search do, and --memory-mb
    # bounds them too
    now = clock_named(args.clock)
    no_deadline = args.timeout <= 0 and args.max_nodes is not None
    deadline = INF if no_deadline else now() + max(0.0, args.timeout)
    reading = Limits(deadline, _budget(args.memory_mb), clock=now)
    insert = args.insert
    phase = "parsing"
    stopped: PlanResult | None = None
    try:
        with under_limits(reading):
            domain = _read(args.domain, "domain")
            if isinstance(domain, str):
                print(domain, file=sys.stderr)
                return 2
            problem = _read(args.problem, "problem")
            if isinstance(problem, str):
                print(problem, file=sys.stderr)
                return 2
            assert isinstance(domain, Domain) and isinstance(problem, Problem)
            if args.tasks is not None and not Path(args.tasks).is_file():
                print(f"hddl plan: {args.tasks}: no such file", file=sys.stderr)
                return 2
            if insert is not None and insert < -1:
                print("hddl plan: error: --insert K needs K >= 0", file=sys.stderr)
                return 2
            # a limit hit by the last tokens parsed is parsing's
            reading.check()
            reading.check_memory()
            # the PANDA chain reads the user's files (its messages then cite their lines)
            # unless a goal problem was built from them
            tool_inputs: tuple[object, object] = (args.domain, args.problem)
            if problem.htn is None or args.tasks is not None:
                # a PDDL problem: its goal problem, as hddl.goal_problem builds it
                from ..goals import GoalProblemError, build_goal_problem

                phase = "building the goal problem"
                try:
                    goal = build_goal_problem(domain, problem, tasks=args.tasks)
                except (GoalProblemError, ParseError) as exc:
                    print(f"{exc}\nhddl plan: {args.problem}: cannot build the goal problem",
                          file=sys.stderr)
                    return 2
                reading.check()
                reading.check_memory()
                for d in goal.report:
                    print(f"hddl plan: {d}", file=sys.stderr)
                domain, problem = goal.domain, goal.problem
                tool_inputs = (domain, problem)
    except (Stop, MemoryError) as exc:
        outcome = exc.outcome if isinstance(exc, Stop) else "oom"
        stopped = stopped_while(outcome, phase, PlanStats(search=args.search), t0, reading.memory_mb)
        # the traceback holds the parser's frames, with the tokens and the part of the AST
        # built so far: freeing millions of objects takes up to a second, so it is done when
        # the command returns, after the result is out
        held = exc  # noqa: F841
    if stopped is not None:
        result = stopped
    elif args.planner == "panda" and insert is not None:
        print("hddl plan: error: --insert is for the embedded planner", file=sys.stderr)
        return 2
    else:
        assert isinstance(domain, Domain) and isinstance(problem, Problem)
        read_s = time.monotonic() - t0
        left = None if no_deadline else max(0.0, deadline - now())
        if args.planner == "panda":
            from ..backends import panda

            result = panda.plan(*tool_inputs, timeout=args.timeout if left is None else left)
        else:
            result = plan(
                domain,
                problem,
                timeout=left,
                memory_mb=_budget(args.memory_mb),
                search=args.search,
                max_nodes=args.max_nodes,
                insertion=insert is not None,
                max_insertions=None if insert is None or insert < 0 else insert,
                clock=args.clock,
            )
        if result.status is PlanStatus.TIMEOUT and left is not None:
            # the planner got what reading left of --timeout: the user's figure is the limit
            result.message = result.message.replace(f"within {left:g} s", f"within {args.timeout:g} s", 1)
        # the command's time: reading and parsing included
        result.stats.extra["time_read"] = read_s
        result.stats.time_total += read_s
    if result.status is PlanStatus.ERROR:
        # the grounder's message starts with file:line:column when it has a location
        print(f"hddl plan: error: {result.message}", file=sys.stderr)
        if args.format == "json":
            import json

            doc = {"status": result.status.value, "message": result.message, "plan": None}
            sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")
        return 2
    if result.status is PlanStatus.MEMOUT and args.memory_mb is not None:
        # the run's budget was what the process had left: name the limit the user gave
        result.message = f"the process's memory limit of {args.memory_mb:g} MiB was exceeded " + (
            "while " + result.message.rsplit("while ", 1)[1] if "while " in result.message else "")
    text = write_plan(result.plan) if result.plan is not None else ""
    if args.format == "json":
        import json

        doc = {
            "status": result.status.value,
            "message": result.message,
            "planner": result.planner,
            "plan": plan_to_dict(result.plan) if result.plan is not None else None,
            "ipc": text or None,
            "stats": result.stats.to_dict(),
        }
        if insert is not None:
            doc["insertions"] = [
                {"position": i.position, "after": i.after, "name": i.name, "args": list(i.args)}
                for i in result.insertions
            ]
        out = json.dumps(doc, indent=2, sort_keys=True) + "\n"
    else:
        out = text
    if args.output:
        _write_atomic(Path(args.output), out)
    else:
        sys.stdout.write(out)
    s = result.stats
    if args.format == "ipc" or args.output:
        length = len(result.plan) if result.plan is not None else "-"
        print(
            f"{result.status.value}: {result.message or 'plan found'} "
            f"(length {length}, {s.time_total:.3f} s, ground {s.time_ground:.3f} s, "
            f"{s.nodes_expanded} nodes, {s.search})",
            file=sys.stderr,
        )
        for i in result.insertions:
            print(
                f"inserted: step {i.position} {i.action} (after {i.after} of the hierarchy's steps)",
                file=sys.stderr,
            )
    return 0 if result.status is PlanStatus.SOLVED else 1


def _write_atomic(path: Path, text: str) -> None:
    from ..files import atomic_write_text

    atomic_write_text(path, text)
