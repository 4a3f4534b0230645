"""PANDA (pandaPI) as an external validator and planner.

``check`` runs ``pandaPIparser -C DOMAIN PROBLEM OUT.htn`` and turns what it prints into
diagnostics.  Measured behaviour it has to cope with: messages such as ``Task drive has the
predicate "roadx" in its precondition, which is not declared.`` or ``Method m-drive task fly does
not exist.`` name a declaration but no line (we place them on the declaration); ``Parse error in
file X in line 21`` is followed by the reason on the next line; the exit status is 255 for many
errors but 0 for others that only print a message; a partial output file is left even on failure.

``plan`` runs the whole chain ``pandaPIparser`` -> ``pandaPIgrounder`` -> ``pandaPIengine -t S``
under one overall deadline and converts the plan back with ``pandaPIparser -c`` (whose output
lacks the closing ``<==``).  The engine reports ``- Status: Solved``, ``- Status: Timeout`` or
``- Status: Proven unsolvable``; the grounder may stop early with ``Goal is unreachable``.

>>> find_parser() is None or isinstance(find_parser(), str)
True
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from .. import codes
from ..diagnostics import Diagnostic, Report
from ..planner.result import PlanResult, PlanStats, PlanStatus
from ..source import Source, Span
from .locate import declaration_span, line_span
from .process import RunResult, RunStatus, find_tool, materialize, run, workdir

__all__ = ["ENV", "TOOL", "check", "find_engine", "find_grounder", "find_parser", "parse_messages", "plan"]

TOOL = "pandaPIparser"
ENV = "HDDL_PANDA_PARSER"

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_PARSE_ERROR = re.compile(r"Parse error in file (?P<file>.*?) in line (?P<line>\d+)", re.IGNORECASE)
_TASK_MSG = re.compile(r"^(?P<kind>Task|Method|Action)\s+(?P<name>[^\s\"]+)", re.IGNORECASE)
_ERROR_WORDS = re.compile(
    r"not declared|does not exist|are given|undefined|unknown|error|invalid|mismatch|not defined|expecting",
    re.IGNORECASE,
)


def find_parser() -> str | None:
    return find_tool(ENV, "pandaPIparser")


def find_grounder() -> str | None:
    return find_tool("HDDL_PANDA_GROUNDER", "pandaPIgrounder")


def find_engine() -> str | None:
    return find_tool("HDDL_PANDA_ENGINE", "pandaPIengine")


def _minimal_problem(domain_text: str) -> str:
    m = re.search(r"\(\s*domain\s+([^\s()]+)", domain_text, re.IGNORECASE)
    name = m.group(1) if m else "domain"
    return f"(define (problem hddl-check) (:domain {name})\n  (:htn :parameters () :subtasks (and))\n  (:init))\n"


def check(domain: object, problem: object | None = None, *, timeout: float = 30.0) -> Report:
    """Run pandaPIparser on a domain (and problem) and return its findings as a Report.

    Without a problem, a minimal one (empty initial network) is generated so the domain is
    checked alone.  A missing tool gives an H961 info; a crash or timeout an H960 warning.
    """
    exe = find_parser()
    if exe is None:
        return Report([codes.make("H961", f"{TOOL} not found (put it on PATH or set {ENV}); PANDA check skipped", None)])
    with workdir("hddl-panda-") as tmp:
        dpath, dname = materialize(domain, tmp, "domain.hddl")
        if problem is None:
            ppath: Path = tmp / "problem.hddl"
            ppath.write_text(_minimal_problem(dpath.read_text(encoding="utf-8", errors="replace")), encoding="utf-8")
            pname: str | None = None
        else:
            ppath, pname = materialize(problem, tmp, "problem.hddl")
        result = run([exe, "-C", str(dpath), str(ppath), str(tmp / "out.htn")], timeout=timeout, cwd=tmp)
        dn, pn = dname or "<domain>", pname or "<problem>"
        files = {str(dpath): (dn, _read(dpath, dn)), str(ppath): (pn, _read(ppath, pn))}
        diags = _diagnostics(result, files, timeout)
        sources = {name: src for name, src in files.values() if src is not None}
    return Report(diags, sources)


def _read(p: Path, name: str) -> Source | None:
    try:
        return Source(p.read_text(encoding="utf-8", errors="replace"), name)
    except OSError:
        return None


def _diagnostics(result: RunResult, files: dict[str, tuple[str, Source | None]], timeout: float) -> list[Diagnostic]:
    if result.status is RunStatus.NOT_STARTED:
        return [codes.make("H960", f"{TOOL} could not be started: {result.error}", None)]
    if result.status is RunStatus.TIMEOUT:
        return [codes.make("H960", f"{TOOL} did not finish within {timeout:g} s", None)]
    failed = result.returncode != 0
    diags = parse_messages(result.output, files, failed=failed)
    if failed and not diags:
        diags.append(
            codes.make("H950", f"{TOOL} failed with exit status {result.returncode} and printed no message", None)
        )
    return diags


def parse_messages(
    output: str, files: dict[str, tuple[str, Source | None]], *, failed: bool
) -> list[Diagnostic]:
    """Diagnostics from pandaPIparser's output.

    `files` maps the paths the tool saw to (display name, source); the first entry is the
    domain.  Messages that name a task, action or method are placed on its declaration.
    """
    lines = [_ANSI.sub("", x).strip() for x in output.splitlines()]
    lines = [x for x in lines if x]
    diags: list[Diagnostic] = []
    domain_name, domain_src = next(iter(files.values()), ("<domain>", None))
    i = 0
    while i < len(lines):
        text = lines[i]
        m = _PARSE_ERROR.search(text)
        if m:
            detail = lines[i + 1] if i + 1 < len(lines) and not _PARSE_ERROR.search(lines[i + 1]) else ""
            i += 2 if detail else 1
            name, src = _file(files, m.group("file"))
            line = int(m.group("line"))
            msg = f"{text}: {detail}" if detail else text
            diags.append(codes.make("H952", f"pandaPIparser: {msg}", line_span(src, name, line), context="pandaPIparser"))
            continue
        i += 1
        span: Span | None = None
        context = "pandaPIparser"
        t = _TASK_MSG.match(text)
        if t:
            kind = "method" if t.group("kind").lower() == "method" else "task"
            span = declaration_span(domain_src, domain_name, kind, t.group("name"))
            context = f"{kind} {t.group('name')}"
        code = "H950" if failed or _ERROR_WORDS.search(text) else "H951"
        diags.append(codes.make(code, f"pandaPIparser: {text}", span, context=context))
    return diags


def _file(files: dict[str, tuple[str, Source | None]], reported: str) -> tuple[str, Source | None]:
    reported = reported.strip().strip("'\"")
    for path, (name, src) in files.items():
        if path == reported or Path(path).name == Path(reported).name:
            return name, src
    return reported, None


# -------------------------------------------------------------------------------- planning

_STATUS = re.compile(r"Status:\s*(?P<s>[A-Za-z ]+)")
_NODES = re.compile(r"Generated (?P<n>\d+) search nodes")


def plan(domain: object, problem: object, *, timeout: float = 60.0) -> PlanResult:
    """Solve with the PANDA chain under one overall deadline of `timeout` seconds.

    Inputs may be ASTs (written with :func:`hddl.dumps`), HDDL text or paths.
    """
    tools = {"pandaPIparser": find_parser(), "pandaPIgrounder": find_grounder(), "pandaPIengine": find_engine()}
    missing = [n for n, p in tools.items() if p is None]
    if missing:
        return PlanResult(
            PlanStatus.ERROR,
            message=f"not found: {', '.join(missing)} (put them on PATH or set HDDL_PANDA_PARSER, "
            "HDDL_PANDA_GROUNDER, HDDL_PANDA_ENGINE)",
            planner="panda",
        )
    parser, grounder, engine = (str(tools[n]) for n in ("pandaPIparser", "pandaPIgrounder", "pandaPIengine"))
    start = time.monotonic()
    deadline = start + timeout
    stats = PlanStats(search="pandaPIengine (default)")

    def left() -> float:
        return deadline - time.monotonic()

    def result(status: PlanStatus, message: str = "", p: object = None) -> PlanResult:
        stats.time_total = time.monotonic() - start
        return PlanResult(status, p, message, stats, planner="panda")  # type: ignore[arg-type]

    with workdir("hddl-panda-plan-") as tmp:
        try:
            dpath, _ = materialize(domain, tmp, "domain.hddl")
            ppath, _ = materialize(problem, tmp, "problem.hddl")
        except (OSError, TypeError) as e:
            return result(PlanStatus.ERROR, f"cannot prepare the input: {e}")
        htn, sas, raw, actual = tmp / "problem.htn", tmp / "problem.sas", tmp / "plan.original", tmp / "plan.actual"

        r = run([parser, str(dpath), str(ppath), str(htn)], timeout=left(), cwd=tmp)
        if r.status is RunStatus.TIMEOUT:
            return result(PlanStatus.TIMEOUT, "pandaPIparser timed out")
        if r.status is RunStatus.NOT_STARTED or r.returncode != 0 or not htn.is_file():
            return result(PlanStatus.ERROR, f"pandaPIparser failed: {_tail(r)}")

        r = run([grounder, str(htn), str(sas)], timeout=left(), cwd=tmp)
        stats.time_ground = time.monotonic() - start
        if r.status is RunStatus.TIMEOUT:
            return result(PlanStatus.TIMEOUT, "pandaPIgrounder timed out")
        if re.search(r"unreachable|unsolvable", r.output, re.IGNORECASE) and (
            not sas.is_file() or sas.stat().st_size == 0
        ):
            return result(PlanStatus.UNSOLVABLE, f"pandaPIgrounder: {_tail(r)}")
        if r.status is RunStatus.NOT_STARTED or r.returncode != 0 or not sas.is_file():
            if _memout(r):
                return result(PlanStatus.MEMOUT, "pandaPIgrounder ran out of memory")
            return result(PlanStatus.ERROR, f"pandaPIgrounder failed: {_tail(r)}")

        seconds = max(1, int(left()))
        t0 = time.monotonic()
        r = run([engine, "-t", str(seconds), str(sas)], timeout=max(0.5, left()), cwd=tmp)
        stats.time_search = time.monotonic() - t0
        n = _NODES.search(r.output)
        if n:
            stats.nodes_generated = int(n.group("n"))
        if r.status is RunStatus.TIMEOUT:
            return result(PlanStatus.TIMEOUT, f"pandaPIengine did not finish within {timeout:g} s")
        m = _STATUS.search(r.stdout)
        status = m.group("s").strip().lower() if m else ""
        if status.startswith("solved"):
            raw.write_text(r.stdout, encoding="utf-8")
            c = run([parser, "-c", str(raw), str(actual)], timeout=max(0.5, left()), cwd=tmp)
            if c.status is not RunStatus.OK or not actual.is_file():
                return result(PlanStatus.ERROR, f"pandaPIparser -c could not convert the plan: {_tail(c)}")
            from ..parsing import load_plan

            p, rep = load_plan(Source(actual.read_text(encoding="utf-8", errors="replace"), "plan.actual"))
            if p is None or not rep.ok:
                return result(PlanStatus.ERROR, f"the converted plan does not parse: {rep.to_text(summary=False)}")
            return result(PlanStatus.SOLVED, "", p)
        if status.startswith("timeout"):
            return result(PlanStatus.TIMEOUT, f"pandaPIengine reached its time limit ({seconds} s)")
        if status.startswith("proven unsolvable") or status.startswith("unsolvable"):
            return result(PlanStatus.UNSOLVABLE, "pandaPIengine: proven unsolvable")
        if _memout(r):
            return result(PlanStatus.MEMOUT, "pandaPIengine ran out of memory")
        return result(PlanStatus.ERROR, f"pandaPIengine gave no status (exit {r.returncode}): {_tail(r)}")


def _memout(r: RunResult) -> bool:
    return bool(re.search(r"bad_alloc|out of memory|memory limit", r.output, re.IGNORECASE))


def _tail(r: RunResult, n: int = 5) -> str:
    if r.error:
        return r.error
    lines = [x for x in _ANSI.sub("", r.output).splitlines() if x.strip()]
    return " | ".join(lines[-n:]) if lines else f"exit status {r.returncode}"
