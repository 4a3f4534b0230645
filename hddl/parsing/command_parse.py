"""``hddl parse FILE [--json]``: parse a domain, problem, task file or IPC plan.

Prints a one-line summary (or the AST as JSON with ``--json``) on stdout and every diagnostic
compiler-style on stderr.  Exit status: 0 parsed (warnings allowed), 2 syntax errors or an
unreadable file; never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..diagnostics import Severity
from ..source import Source

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="an HDDL/PDDL domain, problem, task file or IPC 2020 plan")
    parser.add_argument("--json", action="store_true", help="print the AST as JSON")
    parser.add_argument("--spans", action="store_true", help="with --json: include source spans")
    parser.add_argument(
        "--kind",
        choices=["domain", "problem", "tasks", "plan"],
        default=None,
        help="what the file must be (default: detected)",
    )


def _is_plan(text: str) -> bool:
    return "==>" in text and "(define" not in text.lower()


def run(args: argparse.Namespace) -> int:
    from ..export import to_json
    from . import load
    from .plan import load_plan

    path: Path = args.file
    try:
        source = Source.from_path(path)
    except OSError as e:
        print(f"{path}: error: cannot read the file: {e.strerror or e}", file=sys.stderr)
        return 2
    kind = args.kind
    node: object
    if kind == "plan" or (kind is None and _is_plan(source.text)):
        node, report = load_plan(source)
    else:
        parsed = load(source, kind=kind)
        node, report = parsed.node, parsed.report
    if len(report):
        print(report.to_text(), file=sys.stderr)
    failed = node is None or any(d.severity is Severity.ERROR for d in report)
    if failed:
        return 2
    if args.json:
        print(to_json(node, spans=args.spans))
    else:
        print(f"{path}: {node!r}")
    return 0
