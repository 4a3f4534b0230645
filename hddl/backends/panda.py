"""PANDA (pandaPI) as an external validator, plan verifier and planner.

Everything here is mapped from what the real tools print (recorded in
``../shared/backends/transcripts``; ``tests/test_backends.py`` replays those recordings):

* ``pandaPIparser`` always writes a configuration banner to stderr ("pandaPIparser is configured
  as follows" and indented option lines) and ``Parsing FILE`` lines to stdout: these are never
  findings.  Its findings repeat (one line per grounding of a method), name a declaration but no
  line (``Method m-deliver task fly-to does not exist.``), or, for syntax errors, a file and a
  line followed by bison's reason; syntax errors keep their ANSI colours even with ``-C``.
  Errors exit 255; some errors (a subtask of the wrong arity, an undefined object) are accepted
  silently with 0.
* ``pandaPIparser -v`` prints ``Plan verification result: true`` only for a proven plan; exit 1
  means a false plan *or* a file it cannot open, and an empty plan prints only ``No plan
  provided`` with exit 0, right or wrong.  It can crash (SIGSEGV).
* ``pandaPIgrounder`` says ``Goal is unreachable ...``, exits 0 and leaves an empty file (on which
  the engine would allocate until ``std::bad_alloc``).
* ``pandaPIengine`` exits 0 for ``Solved``, ``Proven unsolvable`` and ``Timeout`` alike; its
  ``-t`` counts whole seconds of search only.  Without ``:htn`` it segfaults.

>>> [d.message for d in parse_messages("pandaPIparser is configured as follows\\n  Mode: parsing mode\\n"
...     "Parsing d.hddl\\nMethod m task fly does not exist.\\n", {}, failed=True)]
['pandaPIparser: Method m task fly does not exist.']
"""

from __future__ import annotations

import enum
import math
import re
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from .. import codes
from ..diagnostics import Diagnostic, Report
from ..planner.limits import clock_named
from ..planner.result import PlanResult, PlanStats, PlanStatus
from ..source import Source, Span
from .locate import line_span
from .process import RunResult, RunStatus, find_tool, materialize, run, workdir

__all__ = [
    "ENGINE_OPTIONS",
    "ENV",
    "TOOL",
    "Verdict",
    "VerifyResult",
    "check",
    "find_engine",
    "find_grounder",
    "find_parser",
    "parse_messages",
    "parse_verification",
    "plan",
    "signal_name",
    "verify",
]

TOOL = "pandaPIparser"
ENV = "HDDL_PANDA_PARSER"
#: the engine's search configuration (greedy best-first with rc2(ff), as PANDA's panda.sh)
ENGINE_OPTIONS = ("-g", "none", "-H", "rc2(ff)")

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_BANNER = "pandaPIparser is configured as follows"
#: lines that are never findings: progress, and the explanation PANDA appends to an error
_NOISE = re.compile(
    r"^(Parsing \S.*|Reading plan given as input|This is likely a modelling error\.?"
    r"|Can't write a valid domain\. Exiting \.\.\.|Checking the given plan \.\.\.)$"
)
_PARSE_ERROR = re.compile(r"Parse error in file (?P<file>.*?) in line (?P<line>\d+)", re.IGNORECASE)
_CANT_OPEN = re.compile(r"^I can't open (?P<file>.*)!$")
#: (pattern, kind of the declaration named, group of the symbol the finding is about)
_FINDINGS: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"^There is no declaration of the subtask (?P<sym>\S+) in the input"), ""),
    (re.compile(r"^Method (?P<decl>\S+) has the subtask \([^)]*\) (?P<sym>[^\s.]+)\."), "method"),
    (re.compile(r"^Method (?P<decl>\S+) task (?P<sym>\S+) does not exist"), "method"),
    (re.compile(r"^Method (?P<decl>\S+) abstract task (?P<sym>\S+) has"), "method"),
    (re.compile(r"^Task (?P<decl>\S+) has the predicate \"(?P<sym>[^\"]+)\""), "task"),
    (re.compile(r"^Task (?P<decl>\S+) predicate [+-]?(?P<sym>\S+) does not exist"), "task"),
    (re.compile(r"^Task (?P<decl>\S+) precondition on [+-]?(?P<sym>[^\s:]+):"), "task"),
    (re.compile(r"^Duplicate (?:\w+ )?task (?P<decl>\S+)"), "task"),
    (re.compile(r"^(?P<kind>Method|Task|Action) (?P<decl>[^\s\"]+)"), ""),
)
_ERROR_WORDS = re.compile(
    r"not declared|does not exist|are given|undefined|unknown|error|invalid|mismatch|not defined|expecting|no declaration",
    re.IGNORECASE,
)


def find_parser() -> str | None:
    return find_tool(ENV, "pandaPIparser")


def find_grounder() -> str | None:
    return find_tool("HDDL_PANDA_GROUNDER", "pandaPIgrounder")


def find_engine() -> str | None:
    return find_tool("HDDL_PANDA_ENGINE", "pandaPIengine")


def signal_name(returncode: int | None) -> str | None:
    """``SIGSEGV`` for a process killed by signal 11 (return code -11, or 139 from a shell).

    >>> signal_name(-11), signal_name(134), signal_name(255)
    ('SIGSEGV', 'SIGABRT', None)
    """
    if returncode is None:
        return None
    n = -returncode if returncode < 0 else returncode - 128 if 128 < returncode < 160 else 0
    if n <= 0:
        return None
    try:
        return signal.Signals(n).name
    except ValueError:
        return f"signal {n}"


def _clean(text: str) -> list[str]:
    """The lines of a tool's output without ANSI codes, the banner, blank and progress lines."""
    out: list[str] = []
    in_banner = False
    for raw in text.splitlines():
        line = _ANSI.sub("", raw).rstrip()
        if line.strip() == _BANNER:
            in_banner = True
            continue
        if in_banner and line.startswith(" "):
            continue
        in_banner = False
        line = line.strip()
        if line and not _NOISE.match(line):
            out.append(line)
    return out


def _minimal_problem(domain_text: str) -> str:
    m = re.search(r"\(\s*domain\s+([^\s()]+)", domain_text, re.IGNORECASE)
    name = m.group(1) if m else "domain"
    return f"(define (problem hddl-check) (:domain {name})\n  (:htn :parameters () :subtasks (and))\n  (:init))\n"


#: the files a tool saw: path as passed -> (display name, source)
Files = dict[str, tuple[str, Source | None]]


def _inputs(domain: object, problem: object | None, tmp: Path) -> tuple[Path, Path, Files]:
    dpath, dname = materialize(domain, tmp, "domain.hddl")
    if problem is None:
        ppath: Path = tmp / "problem.hddl"
        ppath.write_text(_minimal_problem(_read_text(dpath)), encoding="utf-8")
        pname: str | None = None
    else:
        ppath, pname = materialize(problem, tmp, "problem.hddl")
    dn, pn = dname or "<domain>", pname or "<problem>"
    return dpath, ppath, {str(dpath): (dn, _read(dpath, dn)), str(ppath): (pn, _read(ppath, pn))}


def check(domain: object, problem: object | None = None, *, timeout: float = 30.0) -> Report:
    """Run ``pandaPIparser DOMAIN PROBLEM out.parsed`` and return its findings as a Report.

    Without a problem, a minimal one (empty initial network) is generated so the domain is
    checked alone.  A missing tool gives an H961 info; a crash or timeout an H960 warning.
    """
    exe = find_parser()
    if exe is None:
        return Report([codes.make("H961", f"{TOOL} not found (put it on PATH or set {ENV}); PANDA check skipped", None)])
    with workdir("hddl-panda-") as tmp:
        dpath, ppath, files = _inputs(domain, problem, tmp)
        result = run([exe, str(dpath), str(ppath), str(tmp / "out.parsed")], timeout=timeout, cwd=tmp)
        diags = _diagnostics(result, files, timeout)
        sources = {name: src for name, src in files.values() if src is not None}
    return Report(diags, sources)


def _read_text(p: Path) -> str:
    try:
        return Source.from_path(p).text
    except OSError:
        return ""  # the tool reports the missing file ("I can't open ...", H960)


def _read(p: Path, name: str) -> Source | None:
    try:
        return Source.from_bytes(p.read_bytes(), name)
    except OSError:
        return None


def _failure(result: RunResult, timeout: float, tool: str = TOOL) -> Diagnostic | None:
    """H960 for a tool that did not run to its end (not started, timed out, killed by a signal)."""
    if result.status is RunStatus.NOT_STARTED:
        return codes.make("H960", f"{tool} could not be started: {result.error}", None, context=tool)
    if result.status is RunStatus.TIMEOUT:
        return codes.make("H960", f"{tool} did not finish within {timeout:g} s", None, context=tool)
    sig = signal_name(result.returncode) if result.returncode is not None and result.returncode < 0 else None
    if sig is not None:
        return codes.make("H960", f"{tool} crashed ({sig}); its findings are missing", None, context=tool)
    return None


def _diagnostics(result: RunResult, files: Files, timeout: float) -> list[Diagnostic]:
    failure = _failure(result, timeout)
    if failure is not None and result.status is not RunStatus.OK:
        return [failure]
    failed = result.returncode != 0
    diags = parse_messages(result.output, files, failed=failed)
    if failure is not None:
        diags.append(failure)
    elif failed and not diags:
        diags.append(
            codes.make("H950", f"{TOOL} failed with exit status {result.returncode} and printed no message", None, context=TOOL)
        )
    return diags


@dataclass
class _Finding:
    text: str
    symbol: str | None = None
    kind: str = ""
    decl: str | None = None
    span: Span | None = None
    syntax: bool = False


_TOP = re.compile(r"\b__top(?:_method)?\b")


def parse_messages(output: str, files: Files, *, failed: bool) -> list[Diagnostic]:
    """Diagnostics from pandaPIparser's output (stdout and stderr).

    `files` maps the paths the tool saw to (display name, source); the first entry is the
    domain.  Only findings become diagnostics; the banner, ``Parsing ...`` lines and PANDA's
    closing remarks do not.  A finding repeated, or restated for the same symbol ("There is no
    declaration of the subtask fly-to" / "Method m-deliver task fly-to does not exist."), is one
    diagnostic, placed on the declaration the messages name.
    """
    lines = _clean(output)
    domain_name, domain_src = next(iter(files.values()), ("<domain>", None))
    found: list[_Finding] = []
    by_symbol: dict[str, list[_Finding]] = {}
    seen: set[str] = set()
    i = 0
    while i < len(lines):
        text = lines[i]
        i += 1
        m = _PARSE_ERROR.search(text)
        if m:
            detail = ""
            if i < len(lines) and not _PARSE_ERROR.search(lines[i]):
                detail = lines[i]
                i += 1
            name, src = _file(files, m.group("file"))
            # the file is the span's; the path the tool was given is ours, not the user's
            f = _Finding(f"parse error in line {m.group('line')}" + (f": {detail}" if detail else ""), syntax=True)
            f.span = line_span(src, name, int(m.group("line")))
            found.append(f)
            continue
        c = _CANT_OPEN.match(text)
        if c:
            found.append(_Finding(f"cannot open the input file {c.group('file')}", syntax=True))
            continue
        if text in seen:
            continue
        seen.add(text)
        symbol = kind = decl = None
        for pattern, default_kind in _FINDINGS:
            m = pattern.match(text)
            if m:
                groups = m.groupdict()
                symbol, decl = groups.get("sym"), groups.get("decl")
                kind = (groups.get("kind") or default_kind).lower() or None
                break
        # the same symbol in the same declaration (or in a message that names none) is the
        # same finding restated; in another declaration it is another finding
        prev = next(
            (
                p
                for p in by_symbol.get(symbol.casefold(), [])
                if decl is None or p.decl is None or p.decl.casefold() == decl.casefold()
            ),
            None,
        ) if symbol else None
        if prev is not None:
            if prev.decl is None and decl is not None:
                prev.kind, prev.decl = kind or "", decl
            continue
        if symbol and any(p.text.startswith("There is no declaration") for p in by_symbol.get(symbol.casefold(), [])):
            # "declared with 0 parameters" only restates that the subtask is not declared
            text = f"There is no declaration of the subtask {symbol} in the input"
        f = _Finding(text, symbol, kind or "", decl)
        found.append(f)
        if symbol:
            by_symbol.setdefault(symbol.casefold(), []).append(f)
    # PANDA compiles the initial network into a method "__top_method" of a task "__top"; after
    # an error in the domain (a duplicate task) it may also complain about those, which are
    # not the user's declarations: a consequence, dropped when there is a real finding
    real = [f for f in found if not _TOP.search(f.text)]
    if real:
        found = real
    diags: list[Diagnostic] = []
    for f in found:
        if f.syntax:
            code = "H952" if f.span is not None else "H960"
            diags.append(codes.make(code, f"pandaPIparser: {f.text}", f.span, context=TOOL))
            continue
        span, context = None, TOOL
        if f.decl is not None:
            span, what = _declaration(domain_src, domain_name, f.kind, f.decl)
            context = f"{what} {f.decl}"
        code = "H950" if failed or _ERROR_WORDS.search(f.text) else "H951"
        diags.append(codes.make(code, f"pandaPIparser: {f.text}", span, context=context))
    return diags


def _declaration(src: Source | None, file: str | None, kind: str, name: str) -> tuple[Span | None, str]:
    """The span of the declaration PANDA names and what it is (PANDA calls actions tasks)."""
    kinds = {"method": ("method",), "task": ("task", "action"), "action": ("action", "task")}.get(kind, ("task", "action", "method"))
    if src is not None:
        for k in kinds:
            m = re.search(r"\(\s*:" + k + r"\s+" + re.escape(name) + r"(?=[\s()])", src.text, re.IGNORECASE)
            if m:
                return src.span(m.start(), m.end()), k
    return None, kinds[0]


def _file(files: Files, reported: str) -> tuple[str, Source | None]:
    reported = reported.strip().strip("'\"")
    for path, (name, src) in files.items():
        if path == reported:
            return name, src
    for path, (name, src) in files.items():
        if Path(path).name == Path(reported).name:
            return name, src
    return reported, None


# -------------------------------------------------------------------------------- verification


class Verdict(str, enum.Enum):
    """What ``pandaPIparser -v`` established about a plan."""

    VALID = "valid"  # "Plan verification result: true", the only proof
    INVALID = "invalid"  # "Plan verification result: false"
    UNKNOWN = "unknown"  # no verdict: an empty plan ("No plan provided")
    ERROR = "error"  # the tool failed: missing file, crash (a signal), timeout, not installed


@dataclass(frozen=True, slots=True)
class VerifyResult:
    """PANDA's verdict on a plan, the reason in its words, and the failed checks it printed."""

    verdict: Verdict
    message: str
    details: tuple[str, ...] = ()


_RESULT = re.compile(r"^Plan verification result:\s*(?P<r>true|false)\b", re.IGNORECASE)


def parse_verification(result: RunResult, timeout: float = 30.0) -> VerifyResult:
    """The verdict in the output of ``pandaPIparser -v``; the return code alone proves nothing
    (1 is a false plan and a missing file alike, 0 an empty plan whether it is right or not)."""
    failure = _failure(result, timeout)
    if failure is not None:
        return VerifyResult(Verdict.ERROR, failure.message)
    lines = _clean(result.output)
    verdict = next((m.group("r").lower() for x in lines if (m := _RESULT.match(x))), None)
    checks = [x for x in lines if not _RESULT.match(x)]
    failed = tuple(x for x in checks if not re.search(r":\s*true$", x))
    if verdict == "true":
        return VerifyResult(Verdict.VALID, "pandaPIparser -v: plan verification result: true")
    if verdict == "false":
        reasons = [x for x in failed if not re.search(r":\s*unknown$", x)]
        return VerifyResult(Verdict.INVALID, "pandaPIparser -v: plan verification result: false", tuple(reasons))
    if any(x == "No plan provided" for x in lines):
        return VerifyResult(
            Verdict.UNKNOWN,
            "pandaPIparser -v checks no empty plan ('No plan provided'): no verdict",
        )
    why = " | ".join(failed[-3:]) or f"exit status {result.returncode}"
    return VerifyResult(Verdict.ERROR, f"pandaPIparser -v gave no verdict: {why}")


def verify(domain: object, problem: object, plan: object, *, timeout: float = 30.0) -> VerifyResult:
    """Verify a plan (IPC 2020 format: a path, its text or a :class:`~hddl.ast.Plan`) with
    ``pandaPIparser -C -v``.  Only ``Plan verification result: true`` is a proof; an empty plan
    gets :attr:`Verdict.UNKNOWN` (the tool checks none), a crash or missing file
    :attr:`Verdict.ERROR`."""
    exe = find_parser()
    if exe is None:
        return VerifyResult(Verdict.ERROR, f"{TOOL} not found (put it on PATH or set {ENV})")
    from ..ast import Plan

    with workdir("hddl-panda-verify-") as tmp:
        try:
            dpath, ppath, _ = _inputs(domain, problem, tmp)
            if isinstance(plan, Plan):
                from ..writer import write_plan

                plan_path = tmp / "plan.txt"
                plan_path.write_text(write_plan(plan), encoding="utf-8")
            elif isinstance(plan, str) and "\n" in plan:
                plan_path = tmp / "plan.txt"
                plan_path.write_text(plan, encoding="utf-8")
            else:
                plan_path = Path(str(plan)).resolve()
        except (OSError, TypeError) as e:
            return VerifyResult(Verdict.ERROR, f"cannot prepare the input: {e}")
        if not plan_path.is_file():
            return VerifyResult(Verdict.ERROR, f"plan file {plan} does not exist")
        r = run([exe, "-C", "-v", str(dpath), str(ppath), str(plan_path)], timeout=timeout, cwd=tmp)
    return parse_verification(r, timeout)


# -------------------------------------------------------------------------------- planning

_STATUS = re.compile(r"^- Status:\s*(?P<s>.+?)\s*$", re.MULTILINE)
_NODES = re.compile(r"Generated (?P<n>\d+) search nodes")
_UNREACHABLE = re.compile(r"^Goal is unreachable.*$", re.MULTILINE)


#: with ``clock="cpu"``, the chain's wall-clock guard is this many times its CPU limit (plus
#: CPU_WALL_SLACK seconds): on a loaded machine a CPU second takes several wall seconds
CPU_WALL_FACTOR = 6.0
CPU_WALL_SLACK = 30.0


def plan(
    domain: object,
    problem: object,
    *,
    timeout: float = 60.0,
    search_seconds: int | None = None,
    clock: str = "wall",
) -> PlanResult:
    """Solve with the PANDA chain (parser, grounder, ``pandaPIengine -g none -H rc2(ff)``) under
    one deadline of `timeout` seconds, enforced on every tool.

    With ``clock="wall"`` (default) the deadline is wall-clock time.  With ``clock="cpu"`` it is
    the CPU time of the chain's processes added up: each tool runs under an ``RLIMIT_CPU`` of
    what is left (whole seconds, rounded up), a tool stopped by it is a TIMEOUT, and a
    wall-clock guard of ``CPU_WALL_FACTOR * timeout + CPU_WALL_SLACK`` seconds stays against a
    hang.  ``stats.extra`` has ``cpu_seconds`` (the tools' CPU time, either clock) and ``clock``.

    `search_seconds` is the engine's own ``-t`` (whole seconds of search, set-up not counted,
    wall-clock in the engine whatever the clock); by default the time left when the engine
    starts.  Inputs may be ASTs (written with :func:`hddl.dumps`), HDDL text or paths.  A tool
    killed by a signal (but for its CPU limit) is an ERROR naming the signal, never a verdict.
    """
    clock_named(clock)  # ValueError for a clock that does not exist, as hddl.plan reports it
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
    on_cpu = clock == "cpu"
    wall = CPU_WALL_FACTOR * timeout + CPU_WALL_SLACK if on_cpu else timeout
    deadline = start + wall
    cpu_used = 0.0
    stats = PlanStats(search="pandaPIengine " + " ".join(ENGINE_OPTIONS))
    stats.extra = {"clock": clock, "cpu_seconds": 0.0}

    def left() -> float:
        return deadline - time.monotonic()

    def cpu_left() -> float | None:
        return max(0.001, timeout - cpu_used) if on_cpu else None

    def call(argv: list[str]) -> RunResult:
        nonlocal cpu_used
        r = run(argv, timeout=max(0.001, left()), cwd=tmp, cpu_limit=cpu_left())
        cpu_used += r.cpu_seconds or 0.0
        stats.extra["cpu_seconds"] = cpu_used
        return r

    def result(status: PlanStatus, message: str = "", p: object = None) -> PlanResult:
        stats.time_total = time.monotonic() - start
        return PlanResult(status, p, message, stats, planner="panda")  # type: ignore[arg-type]

    def failed(tool: str, r: RunResult) -> PlanResult | None:
        """The result for a tool that did not run to a normal end, else None."""
        if r.status is RunStatus.TIMEOUT:
            what = "wall-clock guard" if on_cpu else "deadline"
            return result(PlanStatus.TIMEOUT, f"{tool} did not finish within the {what} ({wall:g} s)")
        if r.status is RunStatus.NOT_STARTED:
            return result(PlanStatus.ERROR, f"{tool} could not be started: {r.error}")
        if on_cpu and r.cpu_exceeded and cpu_used >= timeout - 1.0:
            return result(PlanStatus.TIMEOUT, f"{tool} used up the CPU time left of {timeout:g} CPU s")
        sig = signal_name(r.returncode) if r.returncode is not None and r.returncode < 0 else None
        if sig is not None:
            if _memout(r):
                return result(PlanStatus.MEMOUT, f"{tool} ran out of memory ({sig}): {_tail(r)}")
            return result(PlanStatus.ERROR, f"{tool} crashed ({sig}): {_tail(r)}")
        return None

    with workdir("hddl-panda-plan-") as tmp:
        try:
            dpath, _ = materialize(domain, tmp, "domain.hddl")
            ppath, _ = materialize(problem, tmp, "problem.hddl")
        except (OSError, TypeError) as e:
            return result(PlanStatus.ERROR, f"cannot prepare the input: {e}")
        parsed, sas, log, converted = tmp / "out.parsed", tmp / "out.psas", tmp / "engine.out", tmp / "plan.txt"

        r = call([parser, str(dpath), str(ppath), str(parsed)])
        if (bad := failed("pandaPIparser", r)) is not None:
            return bad
        if r.returncode != 0 or not parsed.is_file():
            found = "; ".join(d.message for d in parse_messages(r.output, {}, failed=True))
            return result(PlanStatus.ERROR, f"pandaPIparser rejected the input (exit {r.returncode}): {found or _tail(r)}")

        r = call([grounder, str(parsed), str(sas)])
        stats.time_ground = time.monotonic() - start
        if (bad := failed("pandaPIgrounder", r)) is not None:
            return bad
        unreachable = _UNREACHABLE.search(_ANSI.sub("", r.stderr + "\n" + r.stdout))
        if unreachable is not None:
            # it exits 0 and leaves an empty file, on which the engine allocates until it aborts
            return result(PlanStatus.UNSOLVABLE, f"pandaPIgrounder: {unreachable.group(0).strip()} (the state goal cannot be reached)")
        if r.returncode != 0 or not sas.is_file() or sas.stat().st_size == 0:
            if _memout(r):
                return result(PlanStatus.MEMOUT, "pandaPIgrounder ran out of memory")
            return result(PlanStatus.ERROR, f"pandaPIgrounder failed (exit {r.returncode}): {_tail(r)}")

        if left() <= 0 or (on_cpu and cpu_used >= timeout):
            return result(PlanStatus.TIMEOUT, f"the deadline ({timeout:g} {'CPU ' if on_cpu else ''}s) passed during grounding")
        # -t counts whole wall-clock seconds of search only, so the deadline is enforced here
        # (on the CPU clock by the CPU limit; -t is then only the wall-clock guard's rest)
        seconds = search_seconds if search_seconds is not None else max(1, math.floor(left()))
        t0 = time.monotonic()
        r = call([engine, *ENGINE_OPTIONS, "-t", str(seconds), str(sas)])
        stats.time_search = time.monotonic() - t0
        n = _NODES.search(r.stdout)
        if n:
            stats.nodes_generated = int(n.group("n"))
        if (bad := failed("pandaPIengine", r)) is not None:
            return bad
        m = _STATUS.search(r.stdout)
        status = m.group("s").strip().lower() if m else ""
        if status.startswith("solved"):
            log.write_text(r.stdout, encoding="utf-8")
            c = call([parser, "-c", str(log), str(converted)])
            if (bad := failed("pandaPIparser -c", c)) is not None:
                return bad
            if c.returncode != 0 or not converted.is_file():
                return result(PlanStatus.ERROR, f"pandaPIparser -c could not convert the plan: {_tail(c)}")
            from ..parsing import load_plan

            p, rep = load_plan(Source(_read_text(converted), "plan.txt"))
            if p is None or not rep.ok:
                return result(PlanStatus.ERROR, f"the converted plan does not parse: {rep.to_text(summary=False)}")
            return result(PlanStatus.SOLVED, "", p)
        if status.startswith("timeout"):
            return result(PlanStatus.TIMEOUT, f"pandaPIengine reached its search time limit (-t {seconds})")
        if status.startswith("proven unsolvable") or status.startswith("unsolvable"):
            return result(PlanStatus.UNSOLVABLE, "pandaPIengine: proven unsolvable")
        if _memout(r):
            return result(PlanStatus.MEMOUT, "pandaPIengine ran out of memory")
        return result(PlanStatus.ERROR, f"pandaPIengine gave no status (exit {r.returncode}): {_tail(r)}")


def _memout(r: RunResult) -> bool:
    return bool(re.search(r"bad_alloc|out of memory|memory limit", r.output, re.IGNORECASE))


def _tail(r: RunResult, n: int = 3) -> str:
    if r.error:
        return r.error
    lines = _clean(r.output)
    return " | ".join(lines[-n:]) if lines else f"exit status {r.returncode}"
