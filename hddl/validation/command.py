"""``hddl check DOMAIN [PROBLEM] [--plan PLAN [--insert]] [--explain ACTIONS] [--against PDDL]
[--format text|json] [--strict] [--backend native|panda|hddl-parser|all] [--quiet | --severity LEVEL]``.

With ``--plan`` the plan is verified by ``hddl.verify`` and, with ``--backend panda|all``, by
``pandaPIparser -v`` as well: both verdicts are shown (``plan valid: N actions, M
decompositions``), and a disagreement between the two verifiers is an error (H957).
``--explain ACTIONS`` asks whether a primitive action sequence (an IPC 2020 plan file of
primitive lines, e.g. a demonstration's trace) is a refinement of the problem's network (see
:func:`hddl.explain`): info H932 with the root tasks when it is, error H931 at the first
unexplained step when not.  ``--insert`` verifies a task-insertion plan.

Prints compiler-style diagnostics (``path:line:col: error[H201]: message``, the source line and a
caret), then a summary.  Exit status: 0 clean, 1 errors (or warnings with ``--strict``), 2 usage
or I/O error.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from .. import codes
from ..diagnostics import Diagnostic, Report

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
    parser.add_argument(
        "--insert",
        action="store_true",
        help="with --plan: the plan may insert actions (steps outside the decomposition are info H930)",
    )
    parser.add_argument(
        "--explain",
        metavar="ACTIONS",
        help="is this action sequence (a plan file of primitive steps) a refinement of PROBLEM's "
        "network (or, for a problem without :htn, of a sequence of root tasks)?",
    )
    parser.add_argument(
        "--max-nodes", type=int, default=200_000, help="search budget of --explain (expansions)"
    )
    shown = parser.add_mutually_exclusive_group()
    shown.add_argument("-q", "--quiet", action="store_true", help="show errors and warnings only (no infos)")
    shown.add_argument(
        "--severity",
        choices=("error", "warning", "info"),
        default="info",
        help="show findings of this severity and worse (default info: all)",
    )


def _usage(msg: str) -> int:
    print(f"hddl check: error: {msg}", file=sys.stderr)
    return 2


def _semantic(args: argparse.Namespace) -> Report:
    """Verification with insertion, and explanation of an action sequence."""
    from ..parsing import parse_domain, parse_problem

    domain, problem = parse_domain(args.domain), parse_problem(args.problem)
    report = Report([])
    if args.insert:
        from ..verification import verify

        report = report.merge(verify(domain, problem, args.plan, insertion=True))
    if args.explain:
        from ..planner.explain import explain

        result = explain(domain, problem, args.explain, max_nodes=args.max_nodes)
        out = result.report()
        from ..source import Source

        with contextlib.suppress(OSError, UnicodeDecodeError):
            out.sources.setdefault(args.explain, Source.from_path(args.explain))
        report = report.merge(out)
    return report


def run(args: argparse.Namespace) -> int:
    from . import validate

    files = [
        ("domain", args.domain),
        ("problem", args.problem),
        ("plan", args.plan),
        ("PDDL domain", args.against),
        ("actions", args.explain),
    ]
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
    if args.explain and not args.problem:
        return _usage("--explain needs a PROBLEM (or an initial state: a problem without :htn)")
    if args.insert and not args.plan:
        return _usage("--insert needs --plan")

    report = Report([])
    if args.backend in ("native", "all"):
        # an insertion plan is verified here, not by validate(), which knows no insertion
        plan = None if args.insert else args.plan
        report = validate(args.domain, args.problem, plan=plan, against=args.against, strict=args.strict)
        if report.ok and (args.insert or args.explain):
            report = report.merge(_semantic(args))
        elif args.insert or args.explain:
            from .. import codes

            what = "the plan was not verified" if args.insert else "the actions were not explained"
            report = report.merge(
                Report([codes.make("H704", f"{what} because the domain or problem has errors")])
            )
    elif args.plan:
        # both verdicts are shown: the native one comes from hddl.verify
        report = _native_plan_report(args.domain, args.problem, args.plan)
    verdicts: dict[str, str] = {}
    if args.plan:
        verdicts["hddl.verify"] = _native_verdict(report)
    if args.backend in ("panda", "hddl-parser", "all"):
        from ..backends import hddl_parser as hddl_parser
        from ..backends import panda as panda
        from ..backends.combine import combine

        tools = {"panda": [panda], "hddl-parser": [hddl_parser], "all": [panda, hddl_parser]}[args.backend]
        for mod in tools:
            if mod.find_parser() is None and args.backend != "all":
                return _usage(f"{mod.TOOL} not found: put it on PATH or set {mod.ENV}")
            ext = mod.check(args.domain, args.problem, timeout=args.timeout)
            report = combine(report, ext)
            if mod is panda and args.plan and panda.find_parser() is not None:
                vr = panda.verify(args.domain, args.problem, args.plan, timeout=args.timeout)
                verdicts["pandaPIparser -v"] = vr.verdict.value
                report = report.merge(Report(_panda_verdict(vr, verdicts["hddl.verify"])))
        if args.backend != "all":
            # the files were not parsed natively: load them for snippets
            from ..source import Source

            for path in (args.domain, args.problem):
                if path:
                    with contextlib.suppress(OSError):
                        report.sources.setdefault(path, Source.from_path(path))

    from ..diagnostics import Severity

    floor = Severity.WARNING if args.quiet else Severity(args.severity)
    if args.format == "json":
        import json

        doc = json.loads(report.to_json())
        doc["diagnostics"] = [d for d in doc["diagnostics"] if Severity(d["severity"]).rank <= floor.rank]
        if verdicts:
            doc["verdicts"] = verdicts
        print(json.dumps(doc, indent=2))
    else:
        print(report.to_text(min_severity=floor))
        for line in _verdict_lines(report, args.plan, verdicts):
            print(line)
    failed = bool(report.errors) or (args.strict and bool(report.warnings))
    return 1 if failed else 0


def _native_plan_report(domain: str, problem: str, plan: str) -> Report:
    from ..parsing import load
    from ..verification import verify

    d, p = load(domain, kind="domain"), load(problem, kind="problem")
    report = d.report.merge(p.report)
    if d.node is None or p.node is None or not report.ok:
        return report.merge(Report([codes.make("H704", "the plan was not verified natively: the domain or problem has errors", None)]))
    return report.merge(verify(d.node, p.node, plan))  # type: ignore[arg-type]


def _native_verdict(report: Report) -> str:
    if any(d.code == "H704" for d in report):
        return "unknown"
    plan_errors = [d for d in report.errors if "H900" <= d.code <= "H939"]
    return "invalid" if plan_errors else "valid"


def _panda_verdict(vr: object, native: str) -> list[Diagnostic]:
    from ..backends.panda import Verdict, VerifyResult

    assert isinstance(vr, VerifyResult)
    out: list[Diagnostic] = []
    details = "; ".join(vr.details)
    if vr.verdict is Verdict.VALID:
        out.append(codes.make("H954", vr.message, None, context="pandaPIparser"))
    elif vr.verdict is Verdict.INVALID:
        out.append(codes.make("H953", vr.message + (f" ({details})" if details else ""), None, context="pandaPIparser"))
    else:
        out.append(codes.make("H958", vr.message, None, context="pandaPIparser"))
    theirs = {Verdict.VALID: "valid", Verdict.INVALID: "invalid"}.get(vr.verdict)
    if theirs is not None and native in ("valid", "invalid") and theirs != native:
        out.append(
            codes.make(
                "H957",
                f"the verifiers disagree: hddl.verify finds the plan {native}, pandaPIparser -v finds it {theirs}",
                None,
                context="plan",
                hint="one of the two verifiers is wrong; please report it with the domain, problem and plan",
            )
        )
    return out


def _verdict_lines(report: Report, plan: str | None, verdicts: dict[str, str]) -> list[str]:
    if not plan:
        return []
    lines: list[str] = []
    native = verdicts.get("hddl.verify")
    if native == "valid":
        from ..parsing import load_plan
        from ..source import Source

        with contextlib.suppress(OSError):
            p, _ = load_plan(Source.from_path(plan))
            if p is not None:
                lines.append(f"plan valid: {len(p.steps)} actions, {len(p.decompositions)} decompositions")
    elif native == "invalid":
        lines.append(f"plan invalid: {sum(1 for d in report.errors if 'H900' <= d.code <= 'H939')} error(s)")
    else:
        lines.append("plan not verified: the domain or problem has errors")
    panda = verdicts.get("pandaPIparser -v")
    if panda is not None:
        lines.append(f"pandaPIparser -v: {panda}")
    return lines
