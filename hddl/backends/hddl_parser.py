"""HDDL-Parser's ``hddl_analyzer`` as an external validator.

``hddl_analyzer verify DOMAIN [-p PROBLEM]`` prints ``[Error] line 17: subtask goto is not
defined.`` on stderr, or ``[Warning] line 42: ...`` and then ``[Ok]`` on stdout.  It stops at the
first error and always exits 0, so success is read from the output, not the exit status.

>>> [d.code for d in parse_output("[Error] line 3: subtask goto is not defined.", {})]
['H955']
"""

from __future__ import annotations

import re
from pathlib import Path

from .. import codes
from ..diagnostics import Diagnostic, Report
from ..source import Source
from .locate import line_span
from .process import RunStatus, find_tool, materialize, run, workdir

__all__ = ["ENV", "TOOL", "check", "find_parser", "parse_output"]

TOOL = "hddl_analyzer"
ENV = "HDDL_ANALYZER"

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
_MSG = re.compile(r"^\[(?P<kind>Error|Warning|Ok)\]\s*(?:line\s+(?P<line>\d+)\s*:\s*)?(?P<text>.*)$", re.IGNORECASE)
_WORD = re.compile(r"[A-Za-z_][\w-]*")
#: words of the analyzer's own phrasing, not names from the input
_STOP = frozenset(
    ["a", "an", "the", "is", "are", "not", "no", "of", "in", "on", "to", "for", "be", "was", "has", "have", "line", "defined", "declared", "undefined", "unknown", "error", "warning", "task", "subtask", "method", "action", "predicate", "object", "type", "parameter"]
)


def find_parser() -> str | None:
    return find_tool(ENV, "hddl_analyzer", "hddl-analyzer")


def check(domain: object, problem: object | None = None, *, timeout: float = 30.0) -> Report:
    """Run ``hddl_analyzer verify`` and return its findings (at most one error) as a Report."""
    exe = find_parser()
    if exe is None:
        return Report([codes.make("H961", f"{TOOL} not found (put it on PATH or set {ENV}); HDDL-Parser check skipped", None)])
    with workdir("hddl-analyzer-") as tmp:
        dpath, dname = materialize(domain, tmp, "domain.hddl")
        argv = [exe, "verify", str(dpath)]
        files: dict[str, Source | None] = {dname or "<domain>": _read(dpath, dname or "<domain>")}
        if problem is not None:
            ppath, pname = materialize(problem, tmp, "problem.hddl")
            argv += ["-p", str(ppath)]
            files[pname or "<problem>"] = _read(ppath, pname or "<problem>")
        r = run(argv, timeout=timeout, cwd=tmp)
    if r.status is RunStatus.NOT_STARTED:
        return Report([codes.make("H960", f"{TOOL} could not be started: {r.error}", None)])
    if r.status is RunStatus.TIMEOUT:
        return Report([codes.make("H960", f"{TOOL} did not finish within {timeout:g} s", None)])
    diags = parse_output(r.output, files)
    if not diags and not re.search(r"\[Ok\]", r.output, re.IGNORECASE):
        diags.append(codes.make("H960", f"{TOOL} printed neither findings nor [Ok] (exit {r.returncode})", None))
    return Report(diags, {k: v for k, v in files.items() if v is not None})


def _read(p: Path, name: str) -> Source | None:
    try:
        return Source(p.read_text(encoding="utf-8", errors="replace"), name)
    except OSError:
        return None


def parse_output(output: str, files: dict[str, Source | None]) -> list[Diagnostic]:
    """Diagnostics from the analyzer's output; `files` maps display names to sources (domain
    first).  The analyzer names a line but not the file: the file whose line mentions a word of
    the message is chosen, else the domain."""
    diags: list[Diagnostic] = []
    for raw in output.splitlines():
        text = _ANSI.sub("", raw).strip()
        m = _MSG.match(text)
        if not m or m.group("kind").lower() == "ok":
            continue
        code = "H955" if m.group("kind").lower() == "error" else "H956"
        span = None
        if m.group("line"):
            line = int(m.group("line"))
            name, src = _which_file(files, line, m.group("text"))
            span = line_span(src, name, line)
        diags.append(codes.make(code, f"hddl_analyzer: {m.group('text')}", span, context="hddl_analyzer"))
    return diags


def _which_file(files: dict[str, Source | None], line: int, text: str) -> tuple[str | None, Source | None]:
    items = list(files.items())
    if not items:
        return None, None
    words = {w.casefold() for w in _WORD.findall(text)} - _STOP
    for name, src in items:
        if src is not None and line <= src.line_count:
            here = {w.casefold() for w in _WORD.findall(src.line_text(line))}
            if words & here:
                return name, src
    return items[0]
