"""``vision2htn evaluate-dir``: evaluate a folder of generated domains.

File names encode the factors: ``<domain>_<visual>_<model>_<withTask|noTask>_<withExample|noExample>.hddl``
(visual ``null``: no visual input).  Examples::

    vision2htn evaluate-dir outputs-sample --problems planning_files -o eval/
    vision2htn evaluate-dir out/ --problems blocksworld=bw/pddl_problems --tasks blocksworld=bw/tasks.pddl

``--problems PATH`` is a folder holding one subfolder per domain (the study's
``planning_files``), or a folder of level subfolders used for every domain; ``NAME=PATH`` gives
one domain's sets.  Beside each domain's problems, its annotated tasks (``*task*.pddl``) and PDDL
domain (``*domain*.pddl``) are found automatically unless ``--no-discover``.  Every problem of
every domain shares one pool of planner processes.  With ``-o DIR`` the results are kept
(a rerun reuses finished problems) and ``vision2htn report DIR`` makes the report.
Exit status: 0 evaluated, 1 some problem ended in a planner error or a rejected plan, 2 usage
or I/O error.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from .evaluate import add_common, check_limits

NAME = "vision2htn evaluate-dir"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", metavar="DIR", help="the folder of generated domains")
    parser.add_argument("--problems", "-p", action="append", required=True, metavar="[NAME=]PATH",
                        help="problem sets: a folder of domain folders or of level folders, or "
                             "NAME=PATH for one domain (repeatable)")
    parser.add_argument("--tasks", action="append", default=[], metavar="NAME=FILE",
                        help="annotated tasks of a domain (repeatable)")
    parser.add_argument("--pddl-domain", action="append", default=[], metavar="NAME=FILE",
                        help="the PDDL domain of a domain's problems (repeatable)")
    parser.add_argument("--tasks-for", choices=("withTask", "all", "none"), default="withTask",
                        help="which generated domains get the annotated tasks for their goal "
                             "problems (default: %(default)s)")
    parser.add_argument("--no-discover", action="store_true",
                        help="do not look for tasks and PDDL domains beside the problems")
    add_common(parser)
    parser.add_argument("--out", "-o", metavar="DIR", help="keep results, evaluations, observations")
    parser.add_argument("--report", action="store_true", help="write report.md/.html into --out")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress lines")


def _pairs(values: list[str], what: str) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for v in values:
        name, sep, path = v.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"{what} {v!r}: expected NAME=FILE")
        out[name] = Path(path)
    return out


def resolve_problems(values: list[str], domains: set[str]) -> dict[str, Path]:
    """Map domain names to problem roots from ``--problems`` values."""
    from ..config import LEVELS

    out: dict[str, Path] = {}
    for v in values:
        name, sep, path = v.partition("=")
        if sep and name and path and not Path(v).exists():
            out[name] = Path(path)
            continue
        root = Path(v)
        if not root.is_dir():
            raise ValueError(f"--problems {v!r}: not a folder")
        if (root / "pddl_problems").is_dir() or any((root / lv).is_dir() for lv in LEVELS):
            out["*"] = root
            continue
        found = [d for d in sorted(domains) if (root / d).is_dir()]
        if not found:
            raise ValueError(f"--problems {v!r}: holds neither level folders "
                             f"({', '.join(LEVELS)}) nor folders named after the domains "
                             f"({', '.join(sorted(domains)) or 'none found'})")
        for d in found:
            out[d] = root / d
    return out


class _Progress:
    """Problems done, failed and the time left: a tqdm bar on a terminal, a line per problem
    otherwise (logs, CI)."""

    def __init__(self, *, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.bar: Any = None
        self.n = 0
        self.failed = 0
        self.begin = time.monotonic()

    def start(self, total: int) -> None:
        if self.quiet or not self.tty:
            return
        import shutil

        from tqdm import tqdm

        # a terminal that reports no size (a bare pty, some CI consoles) gets a usual one:
        # tqdm would draw an empty bar, or hide it below a screen of zero lines
        size = shutil.get_terminal_size((100, 24))
        self.bar = tqdm(total=total, unit="problem", file=sys.stderr, ncols=size.columns or 100,
                        nrows=size.lines or 24, desc="planning")

    def result(self, file: str, res: Any) -> None:
        self.n += 1
        if res.status.value in ("error", "plan-rejected", "timeout", "memout", "node-limit"):
            self.failed += 1
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.failed} not decided or failed; last: "
                                     f"{res.name} {res.status.value}", refresh=False)
            self.bar.update(1)
            return
        print(f"[{self.n:>4}] {time.monotonic() - self.begin:7.1f}s  {file:<58} "
              f"{res.level:<12} {res.name:<40} {res.status.value}", file=sys.stderr,
              flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def run(args: argparse.Namespace) -> int:
    from ..evaluation import (
        EvaluationError,
        ProblemStatus,
        discover_domain_files,
        evaluate_dir,
        parse_output_name,
    )

    folder = Path(args.folder)
    if not folder.is_dir():
        print(f"{NAME}: not a folder: {folder}", file=sys.stderr)
        return 2
    wrong = check_limits(args)
    if wrong:
        print(f"{NAME}: {wrong}", file=sys.stderr)
        return 2
    names = {p[0] for f in folder.glob("*.hddl") if (p := parse_output_name(f.name))}
    try:
        problems = resolve_problems(args.problems, names)
        tasks = _pairs(args.tasks, "--tasks")
        pddl = _pairs(args.pddl_domain, "--pddl-domain")
    except ValueError as exc:
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    if not args.no_discover:
        for name, root in problems.items():
            t, d = discover_domain_files(root)
            if t is not None:
                tasks.setdefault(name, t)
            if d is not None:
                pddl.setdefault(name, d)
    for label, mapping in (("tasks", tasks), ("PDDL domain", pddl)):
        for name, path in mapping.items():
            if not path.is_file():
                print(f"{NAME}: {label} file of {name!r} not found: {path}", file=sys.stderr)
                return 2
    bar = _Progress(quiet=args.quiet)
    sets: dict[str, Any] = dict(problems)
    try:
        result = evaluate_dir(folder, sets, tasks=tasks, pddl_domains=pddl,
                              tasks_for=args.tasks_for, out=args.out, roots=args.roots,
                              planner=args.planner, timeout=args.timeout, jobs=args.jobs,
                              max_nodes=args.max_nodes, memory_mb=args.memory_mb,
                              strict_problems=args.strict_problems, executor=args.executor,
                              scheduler=args.scheduler, distance=args.distance,
                              on_result=bar.result, on_start=bar.start, clock=args.clock)
    except EvaluationError as exc:
        bar.close()
        print(f"{NAME}: {exc}", file=sys.stderr)
        return 2
    bar.close()
    for f, why in result.skipped.items():
        print(f"{NAME}: skipped {f}: {why}", file=sys.stderr)
    print(result.table())
    worked = sorted({w for e in result.entries for r in e.evaluation.results
                     for w in r.problem_warnings})
    for w in worked:
        print(f"{NAME}: problem flaw worked around: {w}", file=sys.stderr)
    print(f"{len(result.entries)} domain(s), "
          f"{sum(len(e.evaluation.results) for e in result.entries)} problem(s) in "
          f"{result.wall:.1f} s"
          + (f"; {len(result.skipped)} file(s) skipped (see above)" if result.skipped else ""))
    if args.report:
        if not args.out:
            print(f"{NAME}: --report needs --out", file=sys.stderr)
            return 2
        from ..report import write_report

        files = write_report(args.out)
        print(f"report: {files.markdown} {files.html}")
    bad = {ProblemStatus.ERROR, ProblemStatus.PLAN_REJECTED}
    return 1 if any(r.status in bad for e in result.entries for r in e.evaluation.results) else 0
