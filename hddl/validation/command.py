"""``hddl check DOMAIN [PROBLEM] [--plan PLAN] [--against PDDL] [--format text|json] [--strict]
[--backend native|panda|hddl-parser|all]``.

Prints compiler-style diagnostics (``path:line:col: error[H201]: message``, the source line and a
caret), then a summary.  Exit status: 0 clean, 1 errors (or warnings with ``--strict``), 2 usage
or I/O error.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from ..diagnostics import Report

__all__ = ["add_arguments", "run"]

BACKENDS = ("native", "panda", "hddl-parser", "all")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("domain", metavar="DOMAIN", help="HDDL domain file")
    parser.add_argument("problem", metavar="PROBLEM", nargs="?", help="HDDL problem file")
    parser.add_argument("--plan", metavar="PLAN", help="plan (IPC 2020 format) to verify; needs PROBLEM")
    parser.add_argument("--against", metavar="PDDL", help="PDDL domain the HDDL domain was built from")
    parser.add_argument("--format", choices=("text", "json"), default="text", help="output format")
    parser.add_argument("--strict", action="store_true", help="unused actions are errors; warnings fail")
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="native",
        help="validators to run: the native one (default), pandaPIparser, HDDL-Parser, or all",
    )
    parser.add_argument("--timeout", type=float, default=30.0, help="time limit per external tool (s)")


def _usage(msg: str) -> int:
    print(f"hddl check: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from . import validate

    files = [("domain", args.domain), ("problem", args.problem), ("plan", args.plan), ("PDDL domain", args.against)]
    for what, path in files:
        if path is None:
            continue
        if not os.path.exists(path):
            return _usage(f"{what} file '{path}' does not exist")
        if not os.path.isfile(path):
            return _usage(f"{what} '{path}' is not a file")
        if not os.access(path, os.R_OK):
            return _usage(f"{what} file '{path}' is not readable")
    if args.plan and not args.problem:
        return _usage("--plan needs a PROBLEM to verify the plan against")

    report = Report([])
    if args.backend in ("native", "all"):
        report = validate(args.domain, args.problem, plan=args.plan, against=args.against, strict=args.strict)
    if args.backend in ("panda", "hddl-parser", "all"):
        from ..backends import hddl_parser as hddl_parser
        from ..backends import panda as panda

        tools = {"panda": [panda], "hddl-parser": [hddl_parser], "all": [panda, hddl_parser]}[args.backend]
        for mod in tools:
            if mod.find_parser() is None and args.backend != "all":
                return _usage(f"{mod.TOOL} not found: put it on PATH or set {mod.ENV}")
            ext = mod.check(args.domain, args.problem, timeout=args.timeout)
            report = report.merge(ext)
        if args.backend != "all":
            # the files were not parsed natively: load them for snippets
            from ..source import Source

            for path in (args.domain, args.problem):
                if path:
                    with contextlib.suppress(OSError):
                        report.sources.setdefault(path, Source.from_path(path))

    if args.format == "json":
        print(report.to_json())
    else:
        print(report.to_text())
    failed = bool(report.errors) or (args.strict and bool(report.warnings))
    return 1 if failed else 0

