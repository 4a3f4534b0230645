"""Evaluate one HDDL domain on PDDL problem sets: goal problems, planning, plan verification.

For every PDDL problem of every set (basic, intermediate, hard) :func:`evaluate` builds the goal
problem (``hddl.goal_problem``), solves it (``hddl.plan``, or PANDA with ``planner="panda"``),
verifies the plan (``hddl.verify``) and records a :class:`ProblemStatus`, the times and the plan
length.  A problem that is itself flawed (unreadable, undeclared objects, a malformed goal) is
reported as ``FLAWED_PROBLEM`` and not counted against the domain.  A domain that does not parse,
or whose validation finds errors, is ``INVALID_DOMAIN`` on every (sound) problem.

Problems run in parallel processes; each result is appended to a JSONL journal (``out``) as
soon as it completes and is fsync'ed, so an interrupted evaluation resumes where it stopped.
When all problems are done the journal is rewritten, atomically, in the fixed order of the
results (level, then problem name in natural order).

>>> import vision2htn, pathlib
>>> ev = vision2htn.evaluate("domain.hddl", {"basic": ["p1.pddl"]})  # doctest: +SKIP
>>> ev.success_rate("basic"), ev.domain.n_methods  # doctest: +SKIP
(1.0, 7)
"""

from __future__ import annotations

import contextlib
import enum
import hashlib
import importlib
import json
import os
import re
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

import hddl
from hddl.files import atomic_write_text as _atomic_write_text
from hddl.goals import GoalProblemError, build_goal_problem

from .config import LEVELS

__all__ = [
    "DiagnosticRecord",
    "DirEntry",
    "DirEvaluation",
    "DomainSummary",
    "EvalSpec",
    "Evaluation",
    "EvaluationError",
    "ProblemResult",
    "ProblemStatus",
    "SetSummary",
    "append_line",
    "atomic_write_text",
    "discover_domain_files",
    "evaluate",
    "evaluate_dir",
    "evaluate_many",
    "parse_output_name",
    "problem_files",
    "read_jsonl",
    "read_output_name",
]

Planner = Literal["embedded", "panda"]
RootsMode = Literal["auto", "marked", "top", "all"]

#: goal-problem diagnostics that blame the PDDL problem rather than the domain
_PROBLEM_CODES = frozenset({"H940", "H941", "H942", "H945", "H001"})


class EvaluationError(ValueError):
    """Bad arguments to :func:`evaluate` (missing files, no problems); the message says which."""


class ProblemStatus(str, enum.Enum):
    """The verdict on one problem."""

    SOLVED = "solved"
    #: proven: the planner exhausted the search space
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    MEMOUT = "memout"
    #: the planner used up its search budget (``max_nodes`` expansions) without a verdict
    NODE_LIMIT = "node-limit"
    #: the planner failed (or its process died); see ``message``
    ERROR = "error"
    #: the PDDL problem itself is flawed; not counted against the domain
    FLAWED_PROBLEM = "flawed-problem"
    #: the domain does not parse or does not validate, so nothing was planned
    INVALID_DOMAIN = "invalid-domain"
    #: the planner returned a plan that the verifier rejects
    PLAN_REJECTED = "plan-rejected"

    @property
    def counted(self) -> bool:
        """Whether the problem counts in the success rate (every status but FLAWED_PROBLEM)."""
        return self is not ProblemStatus.FLAWED_PROBLEM


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DiagnosticRecord(_Model):
    """A :class:`hddl.Diagnostic` as plain data."""

    code: str
    severity: str
    message: str
    file: str | None = None
    line: int | None = None
    column: int | None = None
    hint: str | None = None
    context: str | None = None

    @classmethod
    def of(cls, d: hddl.Diagnostic) -> DiagnosticRecord:
        s = d.span
        return cls(code=d.code, severity=d.severity.value, message=d.message,
                   file=s.file if s else None, line=s.line if s else None,
                   column=s.column if s else None, hint=d.hint, context=d.context)

    def __str__(self) -> str:
        where = f"{self.file or '<string>'}:{self.line}:{self.column}: " if self.line else ""
        return f"{where}{self.severity}[{self.code}]: {self.message}"


class ProblemResult(_Model):
    """The outcome on one PDDL problem."""

    level: str
    #: the problem file
    problem: str
    #: the file name without suffix
    name: str
    status: ProblemStatus
    #: planner time (seconds; the planner's own total when it reports one)
    time: float = 0.0
    #: the whole chain: goal problem, planning, verification (seconds)
    wall: float = 0.0
    plan_length: int | None = None
    planner: str = "embedded"
    message: str = ""
    diagnostics: list[DiagnosticRecord] = Field(default_factory=list)
    #: flaws of the PDDL problem that were worked around (an object used but never declared,
    #: declared with its inferred type); empty with ``strict_problems``
    problem_warnings: list[str] = Field(default_factory=list)
    stats: dict[str, Any] = Field(default_factory=dict)
    #: the verified plan of a solved problem, in the IPC 2020 format (reports draw its tree)
    plan: str | None = None
    #: identifies the domain text and settings the result belongs to (resuming checks it)
    key: str = ""
    #: ``--distance``: the fewest inserted actions that solve the problem (0 when solved;
    #: None when not computed, or not found within the bound and the time limit)
    distance: int | None = None
    #: the inserted actions, ``"(action args) after step N"``
    inserted: list[str] = Field(default_factory=list)
    #: why the distance is unknown: ``"> K"`` (no solution with K insertions), ``"timeout"``, ...
    distance_note: str = ""


class DomainSummary(_Model):
    """Size and validity of the evaluated domain."""

    name: str | None
    file: str | None
    digest: str
    parsed: bool
    valid: bool
    n_tasks: int | None = None
    n_methods: int | None = None
    n_actions: int | None = None
    #: primitive actions that no method uses as a subtask
    unused_actions: list[str] = Field(default_factory=list)
    root_tasks: list[str] = Field(default_factory=list)
    errors: int = 0
    warnings: int = 0
    diagnostics: list[DiagnosticRecord] = Field(default_factory=list)


class SetSummary(_Model):
    level: str
    problems: int
    #: problems that count (all but the flawed ones)
    counted: int
    solved: int
    flawed: int
    #: solved / counted; None when no problem counts
    success_rate: float | None
    statuses: dict[str, int] = Field(default_factory=dict)
    #: ``--distance``: the mean distance of the counted problems whose distance is known
    #: (solved ones count 0); None without ``--distance`` or when none is known
    mean_distance: float | None = None
    #: counted problems whose distance is known / beyond the bound or undecided
    distance_known: int = 0
    distance_unknown: int = 0


class Evaluation(_Model):
    """Everything :func:`evaluate` found, in a fixed order; ``to_json()``/``read()`` round-trip."""

    domain: DomainSummary
    planner: str
    #: seconds per problem; ``None``: no deadline (the search budget ``max_nodes`` alone)
    timeout: float | None
    roots: str
    results: list[ProblemResult]
    sets: list[SetSummary]
    wall: float = 0.0
    #: the bound K of ``--distance`` (None: distances not computed)
    distance: int | None = None
    #: the search budget per problem (planner expansions; None: none)
    max_nodes: int | None = None
    #: what ``timeout`` counts: ``"wall"`` time or the planner process's ``"cpu"`` time
    clock: Literal["wall", "cpu"] = "wall"

    def limits(self) -> str:
        """The per-problem limits in words: ``"timeout 60 s"`` (``"timeout 60 CPU s"`` with
        ``clock="cpu"``), ``"500000 nodes"``, both.

        >>> Evaluation(domain=DomainSummary(name="d", file=None, digest="", parsed=True,
        ...            valid=True), planner="embedded", timeout=None, roots="auto", results=[],
        ...            sets=[], max_nodes=500000).limits()
        '500000 nodes, no deadline'
        """
        parts = [f"{self.max_nodes} nodes"] if self.max_nodes is not None else []
        unit = "CPU s" if self.clock == "cpu" else "s"
        parts.append(f"timeout {self.timeout:g} {unit}" if self.timeout is not None else "no deadline")
        return ", ".join(parts)

    def mean_distance(self, level: str) -> float | None:
        """The mean task-insertion distance on a problem set (``None`` when not computed)."""
        for s in self.sets:
            if s.level == level:
                return s.mean_distance
        return None

    @property
    def distances(self) -> dict[str, float | None]:
        return {s.level: s.mean_distance for s in self.sets}

    def success_rate(self, level: str) -> float | None:
        """The success rate on a problem set (``None`` when the set is absent or all flawed)."""
        for s in self.sets:
            if s.level == level:
                return s.success_rate
        return None

    @property
    def success(self) -> dict[str, float | None]:
        return {s.level: s.success_rate for s in self.sets}

    def to_json(self) -> str:
        return self.model_dump_json(indent=2)

    def write(self, path: str | Path) -> None:
        """Write as JSON, atomically."""
        atomic_write_text(Path(path), self.to_json() + "\n")

    @classmethod
    def read(cls, path: str | Path) -> Evaluation:
        return cls.model_validate_json(Path(path).read_text(encoding="utf-8"))

    def table(self) -> str:
        """A plain-text table of the results and the success rate per set."""
        graded = self.distance is not None
        rows: list[tuple[str, ...]] = [("level", "problem", "status", "time", "length",
                                        *(("distance",) if graded else ()))]
        for r in self.results:
            dist = (str(r.distance) if r.distance is not None else (r.distance_note or "-"))
            rows.append((r.level, r.name, r.status.value, f"{r.time:.2f}",
                         "" if r.plan_length is None else str(r.plan_length),
                         *((dist,) if graded else ())))
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows]
        for s in self.sets:
            rate = "n/a" if s.success_rate is None else f"{100 * s.success_rate:.0f}%"
            lines.append(f"{s.level}: {s.solved}/{s.counted} solved ({rate})"
                         + (f", {s.flawed} flawed problem(s) not counted" if s.flawed else "")
                         + (f", mean distance {s.mean_distance:.2f}"
                            f" ({s.distance_unknown} beyond {self.distance} or undecided)"
                            if graded and s.mean_distance is not None else ""))
        return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# files


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically: ``hddl.files.atomic_write_text`` (temporary file,
    fsync, ``os.replace``, fsync of the folder), the project's one atomic-write helper."""
    _atomic_write_text(path, text)


def append_line(path: Path, line: str) -> None:
    """Append one line (a single write, then fsync): a crash leaves at most a partial last
    line, which readers skip."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (line.rstrip("\n") + "\n").encode("utf-8")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The complete JSON lines of a journal (a torn last line is skipped)."""
    out: list[dict[str, Any]] = []
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return out
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            value = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(value, dict):
            out.append(value)
    return out


def _natural_key(name: str) -> tuple[Any, ...]:
    return tuple(int(t) if t.isdigit() else t.casefold() for t in re.split(r"(\d+)", name))


def _level_rank(level: str) -> tuple[int, str]:
    return (LEVELS.index(level) if level in LEVELS else len(LEVELS), level)


_PROBLEM_SUFFIXES = (".pddl", ".hddl")


def _files_in(folder: Path) -> list[Path]:
    return sorted((p for p in folder.iterdir() if p.is_file() and p.suffix.lower()
                   in _PROBLEM_SUFFIXES), key=lambda p: _natural_key(p.name))


def problem_files(problem_sets: Mapping[str, str | Path | Sequence[str | Path]] | str | Path,
                  ) -> dict[str, list[Path]]:
    """Normalise problem sets to ``level -> files`` in natural file-name order.

    Accepts a mapping from level to a folder, a file or a list of files, or one folder whose
    subfolders are the levels (``basic/ intermediate/ hard/``; a ``pddl_problems/`` folder
    inside it is looked into as the study lays its files out).

    >>> problem_files({"basic": []})
    {'basic': []}
    """
    out: dict[str, list[Path]] = {}
    if isinstance(problem_sets, (str, Path)):
        root = Path(problem_sets)
        if not root.is_dir():
            raise EvaluationError(f"problem sets: not a folder: {root}")
        if not any(p.is_dir() and p.name in LEVELS for p in root.iterdir()) and (
                root / "pddl_problems").is_dir():
            root = root / "pddl_problems"
        subs = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
                      key=lambda p: _level_rank(p.name))
        if not subs:
            raise EvaluationError(f"problem sets: {root} has no level subfolders "
                                  f"(expected {', '.join(LEVELS)})")
        for sub in subs:
            out[sub.name] = _files_in(sub)
        return out
    for level in sorted(problem_sets, key=_level_rank):
        value = problem_sets[level]
        files: list[Path] = []
        items = [value] if isinstance(value, (str, Path)) else list(value)
        for item in items:
            p = Path(item)
            if p.is_dir():
                files.extend(_files_in(p))
            elif p.is_file():
                files.append(p)
            else:
                raise EvaluationError(f"problem set {level!r}: no such file or folder: {p}")
        out[level] = files
    return out


# ----------------------------------------------------------------------------------------------
# the work of one problem (runs in a worker process)


@dataclass(frozen=True, slots=True)
class _Job:
    index: int
    level: str
    problem: str
    domain_text: str
    domain_file: str | None
    digest: str
    tasks_text: str | None
    tasks_file: str | None
    #: the PDDL domain the problems were written for: decides whether a problem is flawed
    pddl_text: str | None
    pddl_file: str | None
    roots: str
    planner: str
    #: seconds; None: no deadline (``max_nodes`` bounds the run)
    timeout: float | None
    memory_mb: int | None
    #: the domain is invalid: only check whether the problem is flawed
    check_only: bool
    key: str
    #: ``--distance K``: the bound of the task-insertion search for unsolved problems
    distance: int | None = None
    #: "error": undeclared objects make a problem flawed; "declare": declared, with a warning
    undeclared: Literal["error", "declare"] = "declare"
    #: the search budget of each planner run (expansions; None: none)
    max_nodes: int | None = None
    #: what ``timeout`` counts (``hddl.plan``'s ``clock``)
    clock: Literal["wall", "cpu"] = "wall"


_CACHE: dict[tuple[str, str], Any] = {}


def _parse_cached(kind: str, text: str, file: str | None) -> Any:
    """Parse once per worker process (a worker solves many problems of the same domain)."""
    k = (kind, hashlib.sha256(f"{file}\0{text}".encode()).hexdigest())
    if k not in _CACHE:
        if len(_CACHE) > 64:
            _CACHE.clear()
        fn = {"domain": hddl.parse_domain, "tasks": hddl.parse_tasks}[kind]
        _CACHE[k] = fn(text, filename=file)
    return _CACHE[k]


def _records(diags: Iterable[hddl.Diagnostic]) -> list[DiagnosticRecord]:
    return [DiagnosticRecord.of(d) for d in diags]


def _result(job: _Job, status: ProblemStatus, start: float, **kw: Any) -> ProblemResult:
    return ProblemResult(level=job.level, problem=job.problem, name=Path(job.problem).stem,
                         status=status, wall=time.perf_counter() - start, planner=job.planner,
                         key=job.key, **kw)


def _build_goal_problem(job: _Job, domain: Any, problem: Any, tasks: Any,
                        order: str = "total") -> tuple[Any, Any, list[str]]:
    """The domain and problem to plan, and the problem's flaws that were worked around."""
    g = build_goal_problem(domain, problem, tasks=tasks, roots=job.roots, order=order,
                           undeclared=job.undeclared)
    return g.domain, g.problem, [str(d) for d in g.report.diagnostics if d.code == "H946"]


def _problem_flaws(job: _Job, problem: Any) -> list[hddl.Diagnostic] | None:
    """The flaws of the problem against the PDDL domain (``None``: no PDDL domain given)."""
    if job.pddl_text is None:
        return None
    try:
        pddl = _parse_cached("domain", job.pddl_text, job.pddl_file)
    except hddl.ParseError:
        return None
    try:
        build_goal_problem(pddl, problem, roots="all",
                           undeclared=job.undeclared)
    except GoalProblemError as exc:
        return [d for d in exc.diagnostics
                if d.severity is hddl.Severity.ERROR and d.code in _PROBLEM_CODES]
    return []


def _sound_against_pddl(job: _Job, problem: Any) -> bool:
    """True when the PDDL domain is given and the problem has no flaw against it: then what the
    goal problem found wrong is the generated domain's fault (e.g. a predicate it dropped)."""
    flaws = _problem_flaws(job, problem)
    return flaws is not None and not flaws


def _run_planner(job: _Job, domain: Any, problem: Any,
                 timeout: float | None = None) -> hddl.PlanResult:
    limit = job.timeout if timeout is None else timeout
    if job.planner == "panda":
        panda = importlib.import_module("hddl.backends.panda")
        return panda.plan(domain, problem, timeout=limit)  # type: ignore[no-any-return]
    return hddl.plan(domain, problem, **_limits(job, limit))


def _limits(job: _Job, timeout: float | None) -> dict[str, Any]:
    """The keyword arguments of ``hddl.plan`` that bound one run of ``job``."""
    kwargs: dict[str, Any] = {"timeout": timeout}
    if job.memory_mb is not None:
        kwargs["memory_mb"] = job.memory_mb
    if job.max_nodes is not None:
        kwargs["max_nodes"] = job.max_nodes
    if job.clock != "wall":
        kwargs["clock"] = job.clock
    return kwargs


def _solve(job: _Job) -> ProblemResult:
    start = time.perf_counter()
    try:
        return _solve_inner(job, start)
    except Exception as exc:  # a planner bug must not take the evaluation down
        return _result(job, ProblemStatus.ERROR, start, message=f"{type(exc).__name__}: {exc}")


def _solve_inner(job: _Job, start: float) -> ProblemResult:
    cpu_start = time.process_time()
    domain = None
    try:
        domain = _parse_cached("domain", job.domain_text, job.domain_file)
    except hddl.ParseError:
        if not job.check_only:
            raise
    tasks = None
    if job.tasks_text is not None:
        try:
            tasks = _parse_cached("tasks", job.tasks_text, job.tasks_file)
        except hddl.ParseError:
            tasks = None  # reported once by evaluate(); goal problems then use the wrapper
    path = Path(job.problem)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        return _result(job, ProblemStatus.FLAWED_PROBLEM, start,
                       message=f"{path}: cannot read: {exc.strerror or exc}")
    try:
        problem = hddl.parse_problem(text, filename=str(path))
    except hddl.ParseError as exc:
        return _result(job, ProblemStatus.FLAWED_PROBLEM, start,
                       message=f"{path}: does not parse", diagnostics=_records(exc.diagnostics))
    if domain is None:
        flaws = _problem_flaws(job, problem)
        if flaws:
            return _result(job, ProblemStatus.FLAWED_PROBLEM, start, message=str(flaws[0]),
                           diagnostics=_records(flaws))
        return _result(job, ProblemStatus.INVALID_DOMAIN, start,
                       message="the domain does not parse")
    try:
        gdomain, gproblem, worked_around = _build_goal_problem(job, domain, problem, tasks)
    except GoalProblemError as exc:
        diags = list(exc.diagnostics)
        errors = [d for d in diags if d.severity is hddl.Severity.ERROR] or diags
        blame = [d for d in errors if d.code in _PROBLEM_CODES]
        if blame and not _sound_against_pddl(job, problem):
            return _result(job, ProblemStatus.FLAWED_PROBLEM, start, message=str(blame[0]),
                           diagnostics=_records(diags))
        msg = str(errors[0]) if errors else str(exc)
        return _result(job, ProblemStatus.INVALID_DOMAIN, start,
                       message=f"no goal problem: {msg}", diagnostics=_records(diags))
    if job.check_only:
        return _result(job, ProblemStatus.INVALID_DOMAIN, start,
                       message="the domain is invalid; not planned")
    res = _run_planner(job, gdomain, gproblem)
    ptime = float(res.stats.time_total) or 0.0
    if res.status is hddl.PlanStatus.UNSOLVABLE and tasks is not None:
        # goal_problem orders the mapped goal tasks totally (fast, and how problems are usually
        # written); an order can make a problem unsolvable that the goal's dependencies alone
        # do not, so a proof under the total order is checked again without it
        pdomain, pproblem, _ = _build_goal_problem(job, domain, problem, tasks, order="partial")
        # the second run gets what is left of the deadline, and a whole search budget
        remaining = (None if job.timeout is None
                     else job.timeout - (time.process_time() - cpu_start if job.clock == "cpu"
                                         else time.perf_counter() - start))
        if pproblem != gproblem and (remaining is None or remaining > 0.5):
            again = _run_planner(job, pdomain, pproblem, timeout=remaining)
            ptime += float(again.stats.time_total) or 0.0
            res, gdomain, gproblem = again, pdomain, pproblem
            res.message = (res.message + "; " if res.message else "") + (
                "unsolvable with the goal tasks totally ordered; planned with only their "
                "dependencies ordered")
    stats = res.stats.to_dict()
    status_map = {
        hddl.PlanStatus.UNSOLVABLE: ProblemStatus.UNSOLVABLE,
        hddl.PlanStatus.TIMEOUT: ProblemStatus.TIMEOUT,
        hddl.PlanStatus.MEMOUT: ProblemStatus.MEMOUT,
        hddl.PlanStatus.NODE_LIMIT: ProblemStatus.NODE_LIMIT,
        hddl.PlanStatus.ERROR: ProblemStatus.ERROR,
    }
    if res.status is not hddl.PlanStatus.SOLVED or res.plan is None:
        st = status_map.get(res.status, ProblemStatus.ERROR)
        extra = _distance(job, gdomain, gproblem) if st in _DISTANCE_FOR else {}
        return _result(job, st, start, time=ptime or time.perf_counter() - start,
                       message=res.message, stats=stats, problem_warnings=worked_around,
                       **extra)
    report = hddl.verify(gdomain, gproblem, res.plan)
    if not report.ok:
        return _result(job, ProblemStatus.PLAN_REJECTED, start, time=ptime,
                       plan_length=len(res.plan.steps), message=str(report.errors[0]),
                       diagnostics=_records(report.errors), stats=stats,
                       problem_warnings=worked_around)
    return _result(job, ProblemStatus.SOLVED, start, time=ptime, plan_length=len(res.plan.steps),
                   message=res.message, stats=stats, problem_warnings=worked_around,
                   distance=0 if job.distance is not None else None,
                   plan=hddl.write_plan(res.plan))


#: the unsolved verdicts whose distance ``--distance`` computes
_DISTANCE_FOR = (ProblemStatus.UNSOLVABLE, ProblemStatus.TIMEOUT, ProblemStatus.NODE_LIMIT)


def _distance(job: _Job, domain: Any, problem: Any) -> dict[str, Any]:
    """The task-insertion distance of an unsolved problem: the fewest inserted actions (up to
    ``job.distance``) with which the domain solves it, within its own ``job.timeout`` and
    ``job.max_nodes``; each found plan is checked by the verifier with insertion allowed."""
    if job.distance is None or job.planner != "embedded":
        return {}
    k = job.distance
    res = hddl.plan(domain, problem, insertion=True, max_insertions=k,
                    **_limits(job, job.timeout))
    if res.status is hddl.PlanStatus.SOLVED and res.plan is not None:
        verify: Any = hddl.verify
        report = verify(domain, problem, res.plan, insertion=True)
        if not report.ok:
            return {"distance_note": f"insertion plan rejected: {report.errors[0].message}"}
        return {"distance": len(res.insertions),
                "inserted": [f"{i.action} after step {i.after}" for i in res.insertions]}
    if res.status is hddl.PlanStatus.UNSOLVABLE:
        return {"distance_note": f"> {k}"}
    return {"distance_note": res.status.value}


# ----------------------------------------------------------------------------------------------
# running jobs in processes


#: seconds past a problem's planner deadline after which its worker is killed
HARD_LIMIT_GRACE = 30.0
#: a run without a deadline (``max_nodes`` alone) is stopped from outside only if it makes
#: fewer than this many expansions per second: a guard against a hang, far below any machine's
#: speed, so the verdict is the node budget's and never this clock's
BUDGET_BACKSTOP_RATE = 200.0
#: ... and never before this many seconds
BUDGET_BACKSTOP_MIN = 900.0
#: with ``clock="cpu"`` the deadline is in CPU seconds and the backstop in wall seconds: this
#: many times more, so a worker that gets a sixth of a core (a load of 12 on 2 cores) uses its
#: CPU time up before it is stopped
CPU_CLOCK_FACTOR = 6.0


def _hard_limit(job: _Job, grace: float) -> float:
    """Seconds after which the executor stops ``job`` from outside (the planner stops itself
    long before): 1.5 times its deadline (3 times with ``--distance``, which runs a second
    search), or for a run bounded by ``max_nodes`` alone its budget at
    :data:`BUDGET_BACKSTOP_RATE` expansions per second; a deadline in CPU seconds
    (``clock="cpu"``) is widened by :data:`CPU_CLOCK_FACTOR`."""
    runs = 1.5 if job.distance is None else 3.0
    if job.timeout is not None:
        return job.timeout * runs * (CPU_CLOCK_FACTOR if job.clock == "cpu" else 1.0) + grace
    nodes = job.max_nodes if job.max_nodes is not None else 0
    return max(BUDGET_BACKSTOP_MIN, nodes / BUDGET_BACKSTOP_RATE) * runs + grace


def _overdue_message(job: _Job, seconds: float) -> str:
    if job.timeout is not None:
        unit = " CPU" if job.clock == "cpu" else ""
        return (f"the planner ignored its {job.timeout:g}{unit} s limit; stopped after "
                f"{seconds:.0f} s")
    return (f"the planner ran {seconds:.0f} s on a budget of {job.max_nodes} expansions "
            "(a hang); stopped")


def _run_jobs(jobs: Sequence[_Job], workers: int,
              on_result: Callable[[_Job, ProblemResult], None], *,
              worker: Callable[[_Job], ProblemResult] = _solve,
              grace: float | None = None, executor: Any = None) -> dict[int, ProblemResult]:
    """Run the jobs on ``executor`` (default: ``workers`` local processes), each as one unit.

    A job still running well past its planner deadline (the planner enforces its limit from
    inside; this is the backstop: ``1.5 * timeout + grace`` seconds, see :func:`_hard_limit`)
    is recorded as TIMEOUT and
    its worker killed; a job whose worker dies is run once more, then recorded as ERROR.
    ``worker`` must be a module-level function (it is pickled by name).
    """
    from .executors import ExecutorError, Outcome, OutcomeKind, Unit, get_executor

    extra = HARD_LIMIT_GRACE if grace is None else grace
    results: dict[int, ProblemResult] = {}
    if not jobs:
        return results
    try:
        ex = get_executor(executor, workers=workers)
    except ExecutorError as exc:
        raise EvaluationError(str(exc)) from None

    def done(unit: Unit[_Job], out: Outcome[ProblemResult]) -> None:
        job = unit.payload
        if out.kind is OutcomeKind.DONE and out.value is not None:
            res = out.value
        elif out.kind is OutcomeKind.OVERDUE:
            res = _result(job, ProblemStatus.TIMEOUT, time.perf_counter(), time=out.seconds,
                          message=_overdue_message(job, out.seconds))
        elif out.kind is OutcomeKind.LOST:
            res = _result(job, ProblemStatus.ERROR, time.perf_counter(),
                          message=f"the unit was lost: {out.message}")
        else:
            res = _result(job, ProblemStatus.ERROR, time.perf_counter(), message=out.message)
        results[job.index] = res
        on_result(job, res)

    units = [Unit(j.index, j, _hard_limit(j, extra)) for j in jobs]
    try:
        ex.run(worker, units, done)  # type: ignore[arg-type]
    except ExecutorError as exc:
        raise EvaluationError(str(exc)) from None
    finally:
        if ex is not executor:
            ex.close()
    return results


# ----------------------------------------------------------------------------------------------
# preparing and assembling


def _digest(*parts: str | None) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update((p or "").encode())
        h.update(b"\0")
    return h.hexdigest()


def _read(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise EvaluationError(f"{what}: cannot read {path}: {exc.strerror or exc}") from None


def _summarize_domain(text: str, file: str | None, digest: str, roots: str,
                      ) -> tuple[DomainSummary, Any]:
    try:
        domain = hddl.parse_domain(text, filename=file)
    except hddl.ParseError as exc:
        recs = _records(exc.diagnostics)
        return DomainSummary(name=None, file=file, digest=digest, parsed=False, valid=False,
                             errors=sum(r.severity == "error" for r in recs),
                             diagnostics=recs), None
    report = hddl.validate(domain)
    used = {hddl.ast.key(s.task) for m in domain.methods for s in m.subtasks}
    unused = [a.name for a in domain.actions if hddl.ast.key(a.name) not in used]
    try:
        roots_found = [t.name for t in hddl.root_tasks(domain, roots)]
    except Exception:
        roots_found = []
    return DomainSummary(
        name=domain.name, file=file, digest=digest, parsed=True, valid=report.ok,
        n_tasks=len(domain.tasks), n_methods=len(domain.methods), n_actions=len(domain.actions),
        unused_actions=unused, root_tasks=roots_found, errors=len(report.errors),
        warnings=len(report.warnings), diagnostics=_records(report.diagnostics),
    ), domain


@dataclass(slots=True)
class _Prepared:
    summary: DomainSummary
    jobs: list[_Job]
    order: list[tuple[str, Path]]
    planner: str
    timeout: float | None
    roots: str
    out: Path | None
    reused: dict[tuple[str, str], ProblemResult]
    #: journal lines of other evaluations (another domain text or settings), kept as they are
    foreign: list[str]
    distance: int | None = None
    max_nodes: int | None = None
    clock: Literal["wall", "cpu"] = "wall"


def _check_clock(planner: str, clock: str) -> Literal["wall", "cpu"]:
    """``clock`` after checking it: ``"wall"``, or ``"cpu"`` for the embedded planner."""
    if clock not in ("wall", "cpu"):
        raise EvaluationError(f"unknown clock {clock!r} (expected 'wall' or 'cpu')")
    if clock == "cpu" and planner != "embedded":
        raise EvaluationError(f"clock='cpu' is for the embedded planner; the {planner} planner "
                              "has only a wall-clock limit")
    return "cpu" if clock == "cpu" else "wall"


def _check_limits(planner: str, timeout: float | None,
                  max_nodes: int | None) -> float | None:
    """The deadline per problem (``None``: none), after checking that the limits make sense:
    ``max_nodes`` at least 1 and for the embedded planner only; no deadline (``timeout`` None,
    or 0 with ``max_nodes``, as for ``hddl plan --timeout 0 --max-nodes N``) only with a
    budget."""
    if max_nodes is not None:
        if isinstance(max_nodes, bool) or not isinstance(max_nodes, int) or max_nodes < 1:
            raise EvaluationError(f"max_nodes must be a whole number of at least 1, got {max_nodes!r}")
        if planner != "embedded":
            raise EvaluationError("max_nodes is the embedded planner's search budget; the "
                                  f"{planner} planner has only a time limit (timeout)")
        if timeout is not None and timeout <= 0:
            return None
    if timeout is None:
        if max_nodes is None:
            raise EvaluationError("timeout=None (no deadline) needs a search budget (max_nodes)")
        return None
    if timeout <= 0:
        raise EvaluationError(f"timeout must be more than 0 s, got {timeout:g} (0 means no "
                              "deadline only with max_nodes)")
    return float(timeout)


def _prepare(domain: str | Path | hddl.Domain, problem_sets: Any, *, tasks: Any,
             pddl_domain: str | Path | None, roots: str,
             planner: str, timeout: float | None, memory_mb: int | None, plan_invalid: bool,
             out: Path | None, first_index: int = 0, distance: int | None = None,
             strict_problems: bool = False, max_nodes: int | None = None,
             clock: str = "wall") -> _Prepared:
    if distance is not None and distance < 0:
        raise EvaluationError(f"distance must be 0 or more, got {distance}")
    if planner not in ("embedded", "panda"):
        raise EvaluationError(f"unknown planner {planner!r} (expected 'embedded' or 'panda')")
    timeout = _check_limits(planner, timeout, max_nodes)
    run_clock = _check_clock(planner, clock)
    if isinstance(domain, hddl.Domain):
        text, file = hddl.dumps(domain), None
    else:
        file = str(domain)
        text = _read(Path(domain), "domain")
    tasks_text: str | None = None
    tasks_file: str | None = None
    if isinstance(tasks, hddl.TaskAnnotations):
        tasks_text = hddl.dumps(tasks)
    elif tasks is not None:
        tasks_file = str(tasks)
        tasks_text = _read(Path(tasks), "tasks")
    pddl_text = _read(Path(pddl_domain), "PDDL domain") if pddl_domain is not None else None
    pddl_file = str(pddl_domain) if pddl_domain is not None else None
    digest = _digest(text)
    summary, _ast = _summarize_domain(text, file, digest, roots)
    if tasks_text is not None:
        try:
            hddl.parse_tasks(tasks_text, filename=tasks_file)
        except hddl.ParseError as exc:
            summary.diagnostics.extend(_records(exc.diagnostics))
    sets = problem_files(problem_sets)
    undeclared: Literal["error", "declare"] = "error" if strict_problems else "declare"
    key = _digest(digest, tasks_text, pddl_text, roots, planner,
                  repr(timeout if timeout is None else float(timeout)),
                  *(() if distance is None else (f"distance={distance}",)),
                  *(() if max_nodes is None else (f"max_nodes={max_nodes}",)),
                  *(("strict-problems",) if strict_problems else ()),
                  *(("clock=cpu",) if run_clock == "cpu" else ()))
    reused: dict[tuple[str, str], ProblemResult] = {}
    foreign: list[str] = []
    wanted = {(lv, str(f)) for lv, files in sets.items() for f in files}
    if out is not None:
        for rec in read_jsonl(out):
            try:
                r = ProblemResult.model_validate(rec)
            except ValueError:
                continue
            if r.key == key and (r.level, r.problem) in wanted:
                reused[(r.level, r.problem)] = r
            else:
                foreign.append(r.model_dump_json())
    check_only = not summary.parsed or (not summary.valid and not plan_invalid)
    order: list[tuple[str, Path]] = []
    jobs: list[_Job] = []
    for level, files in sets.items():
        for f in files:
            order.append((level, f))
            if (level, str(f)) in reused:
                continue
            jobs.append(_Job(index=first_index + len(jobs), level=level, problem=str(f),
                             domain_text=text, domain_file=file, digest=digest,
                             tasks_text=tasks_text, tasks_file=tasks_file,
                             pddl_text=pddl_text, pddl_file=pddl_file, roots=roots,
                             planner=planner, timeout=timeout, memory_mb=memory_mb,
                             undeclared=undeclared, check_only=check_only, key=key,
                             distance=distance, max_nodes=max_nodes, clock=run_clock))
    return _Prepared(summary, jobs, order, planner, timeout, roots, out, reused,
                     list(dict.fromkeys(foreign)), distance, max_nodes, run_clock)


def _assemble(prep: _Prepared, fresh: Mapping[int, ProblemResult], wall: float) -> Evaluation:
    by_key = dict(prep.reused)
    for job in prep.jobs:
        r = fresh.get(job.index)
        if r is not None:
            by_key[(job.level, job.problem)] = r
    results = [by_key[(lv, str(f))] for lv, f in prep.order if (lv, str(f)) in by_key]
    results.sort(key=lambda r: (_level_rank(r.level), _natural_key(r.name), r.problem))
    sets: list[SetSummary] = []
    levels = sorted({lv for lv, _ in prep.order}, key=_level_rank)
    for level in levels:
        rs = [r for r in results if r.level == level]
        counted = [r for r in rs if r.status.counted]
        solved = sum(r.status is ProblemStatus.SOLVED for r in counted)
        statuses: dict[str, int] = {}
        for r in rs:
            statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        known = [r.distance for r in counted if r.distance is not None]
        sets.append(SetSummary(level=level, problems=len(rs), counted=len(counted),
                               solved=solved, flawed=len(rs) - len(counted),
                               success_rate=(solved / len(counted)) if counted else None,
                               statuses=dict(sorted(statuses.items())),
                               mean_distance=(sum(known) / len(known)) if known and prep.distance is not None else None,
                               distance_known=len(known) if prep.distance is not None else 0,
                               distance_unknown=(len(counted) - len(known)) if prep.distance is not None else 0))
    ev = Evaluation(domain=prep.summary, planner=prep.planner, timeout=prep.timeout,
                    roots=prep.roots, results=results, sets=sets, wall=wall, distance=prep.distance,
                    max_nodes=prep.max_nodes, clock=prep.clock)
    if prep.out is not None:
        # the journal, now complete, in the evaluation's fixed order (other evaluations' lines
        # that shared the file follow, unchanged)
        ours = {r.model_dump_json() for r in results}
        atomic_write_text(prep.out, "".join(
            [r.model_dump_json() + "\n" for r in results]
            + [line + "\n" for line in prep.foreign if line not in ours]))
    return ev


@contextlib.contextmanager
def _executor(spec: Any, jobs: int | None, scheduler: str | None,
              client: Any) -> Iterator[Any]:
    """The executor to run the planner jobs on, closed afterwards when made here."""
    from .executors import Executor, ExecutorError, get_executor

    if isinstance(spec, Executor):
        yield spec
        return
    try:
        ex = get_executor(spec, workers=_workers(jobs), scheduler=scheduler, client=client)
    except ExecutorError as exc:
        raise EvaluationError(str(exc)) from None
    try:
        yield ex
    finally:
        ex.close()


def _workers(jobs: int | None) -> int:
    if jobs is None:
        return os.cpu_count() or 1
    if jobs < 1:
        raise EvaluationError(f"jobs must be at least 1 (got {jobs})")
    return jobs


def evaluate(
    domain: str | Path | hddl.Domain,
    problem_sets: Mapping[str, str | Path | Sequence[str | Path]] | str | Path,
    *,
    tasks: str | Path | hddl.TaskAnnotations | None = None,
    roots: RootsMode = "auto",
    planner: Planner = "embedded",
    timeout: float | None = 60,
    jobs: int | None = None,
    out: str | Path | None = None,
    pddl_domain: str | Path | None = None,
    memory_mb: int | None = None,
    max_nodes: int | None = None,
    plan_invalid: bool = False,
    strict_problems: bool = False,
    executor: Any = None,
    scheduler: str | None = None,
    client: Any = None,
    on_result: Callable[[ProblemResult], None] | None = None,
    distance: int | None = None,
    clock: Literal["wall", "cpu"] = "wall",
) -> Evaluation:
    """Evaluate an HDDL domain on PDDL problem sets.

    ``problem_sets`` maps a level (``basic``/``intermediate``/``hard``) to a folder, a file or
    a list of files, or is one folder with level subfolders.  ``tasks`` is an annotated-tasks
    file given to ``hddl.goal_problem``; ``roots`` how it picks root tasks.  ``jobs`` planner
    processes run at once (default: the CPU count).  ``out`` is a JSONL journal: each result is
    appended as it completes, results already in it (same domain text and settings) are
    reused, and at the end it holds every result in order.  ``plan_invalid`` plans even when
    validation finds errors (the default records INVALID_DOMAIN without planning).
    ``pddl_domain``, the PDDL domain the problems were written for, decides whether a problem
    is flawed: without it, any problem the goal-problem construction rejects as flawed
    (undeclared object, malformed goal, unknown predicate) is not counted; with it, a problem
    that is sound for the PDDL domain but not for the generated one counts against the latter.
    ``distance=K`` (``--distance K``) grades each unsolved problem: the fewest actions that,
    inserted besides those the hierarchy produces, solve it (task insertion, up to ``K``, within
    another ``timeout``); ``ProblemResult.distance`` / ``inserted`` and ``SetSummary.mean_distance``.
    An object that a problem uses but never declares is declared with the type its uses imply
    (as PANDA does; the result's ``problem_warnings`` name it); ``strict_problems`` makes such a
    problem flawed instead.
    ``timeout`` (seconds) and ``max_nodes`` (search expansions, table computations included)
    bound each planner run; a run that uses up its budget is NODE_LIMIT, one that reaches the
    deadline TIMEOUT.  With ``timeout=None`` (or 0) and ``max_nodes`` there is no deadline: each
    verdict — and the node count that reached it — is then the same on every machine and under
    any load (what tests and reproducible studies use).  ``clock="cpu"`` counts ``timeout`` in
    CPU seconds of the planner's process (``hddl.plan``'s ``clock``), so on a shared, loaded
    machine a verdict is the one a quiet machine gives (embedded planner only; journals of
    the two clocks are not mixed).  ``memory_mb`` bounds the memory each
    run may add to its worker's (MEMOUT).
    ``executor`` says where the planner runs go (:mod:`vision2htn.executors`): ``"local"``
    (default: ``jobs`` processes here), ``"dask"`` (a ``LocalCluster`` of ``jobs`` workers, or
    the cluster of ``scheduler="tcp://HOST:PORT"`` or of a ``distributed.Client`` given as
    ``client``), or an :class:`~vision2htn.executors.Executor`; the results are the same.

    >>> ev = evaluate("d.hddl", "problems/", jobs=2, out="eval.jsonl")  # doctest: +SKIP
    >>> print(ev.table())  # doctest: +SKIP
    """
    start = time.perf_counter()
    out_path = Path(out) if out is not None else None
    prep = _prepare(domain, problem_sets, tasks=tasks, pddl_domain=pddl_domain, roots=roots,
                    planner=planner,
                    timeout=timeout, memory_mb=memory_mb, plan_invalid=plan_invalid, out=out_path,
                    distance=distance, strict_problems=strict_problems, max_nodes=max_nodes,
                    clock=clock)

    def done(_job: _Job, res: ProblemResult) -> None:
        if out_path is not None:
            append_line(out_path, res.model_dump_json())
        if on_result is not None:
            on_result(res)

    with _executor(executor, jobs, scheduler, client) as ex:
        fresh = _run_jobs(prep.jobs, _workers(jobs), done, executor=ex)
    return _assemble(prep, fresh, time.perf_counter() - start)


@dataclass(frozen=True, slots=True)
class EvalSpec:
    """One domain to evaluate in :func:`evaluate_many`."""

    domain: str | Path | hddl.Domain
    problem_sets: Any
    tasks: str | Path | hddl.TaskAnnotations | None = None
    out: Path | None = None
    pddl_domain: str | Path | None = None


def evaluate_many(specs: Sequence[EvalSpec], *, roots: RootsMode = "auto",
                  planner: Planner = "embedded", timeout: float | None = 60,
                  jobs: int | None = None, memory_mb: int | None = None,
                  max_nodes: int | None = None, plan_invalid: bool = False,
                  strict_problems: bool = False, executor: Any = None,
                  scheduler: str | None = None, client: Any = None,
                  on_result: Callable[[int, ProblemResult], None] | None = None,
                  distance: int | None = None,
                  on_start: Callable[[int], None] | None = None,
                  clock: Literal["wall", "cpu"] = "wall",
                  ) -> list[Evaluation]:
    """Evaluate several domains with one pool of planner processes (so that a slow domain does
    not leave cores idle); the evaluations come back in the order of ``specs``.  The limits
    (``timeout``, ``max_nodes``, ``memory_mb``, ``clock``) are :func:`evaluate`'s.  ``on_start`` is told how many problems will be planned (those not reused from journals)."""
    start = time.perf_counter()
    preps: list[_Prepared] = []
    owner: dict[int, int] = {}
    all_jobs: list[_Job] = []
    for i, spec in enumerate(specs):
        prep = _prepare(spec.domain, spec.problem_sets, tasks=spec.tasks,
                        pddl_domain=spec.pddl_domain, roots=roots,
                        planner=planner, timeout=timeout, memory_mb=memory_mb,
                        plan_invalid=plan_invalid, out=spec.out, first_index=len(all_jobs),
                        distance=distance, strict_problems=strict_problems,
                        max_nodes=max_nodes, clock=clock)
        preps.append(prep)
        for job in prep.jobs:
            owner[job.index] = i
        all_jobs.extend(prep.jobs)
    # hardest first: long jobs started early finish with the rest
    ordered = sorted(all_jobs, key=lambda j: (-_level_rank(j.level)[0], j.index))
    if on_start is not None:
        on_start(len(ordered))

    def done(job: _Job, res: ProblemResult) -> None:
        i = owner[job.index]
        out = preps[i].out
        if out is not None:
            append_line(out, res.model_dump_json())
        if on_result is not None:
            on_result(i, res)

    with _executor(executor, jobs, scheduler, client) as ex:
        fresh = _run_jobs(ordered, _workers(jobs), done, executor=ex)
    wall = time.perf_counter() - start
    evs: list[Evaluation] = []
    for prep in preps:
        mine = {j.index: fresh[j.index] for j in prep.jobs if j.index in fresh}
        evs.append(_assemble(prep, mine, wall))
    return evs


# ----------------------------------------------------------------------------------------------
# folders of generated domains


_TASK_WORDS = {"withtask": "withTask", "notask": "noTask"}
_EXAMPLE_WORDS = {"withexample": "withExample", "noexample": "noExample"}
#: the scheme, for messages
OUTPUT_NAME_SCHEME = ("<domain>_<visual>_<model>_<withTask|noTask>_<withExample|noExample>.hddl "
                      "(the last three factors in any order)")


def read_output_name(name: str, domains: Iterable[str] = ()) -> tuple[str, dict[str, str]] | str:
    """The domain and factor levels encoded in a generated domain's file name, or the reason
    the name does not encode them.

    The name holds the domain, then the factor words separated by ``_``; each factor is known
    by its own vocabulary, so their order does not matter (the study also wrote
    ``…_withExample_withTask.hddl``): the visual level (``null``: no visual input, ``basic``,
    ``intermediate``, ``hard``), ``withTask``/``noTask``, ``withExample``/``noExample``; the
    words that are none of these form the model's name.  The domain is the words before the
    first factor word — or, when ``domains`` names candidates, the longest of them that the
    name starts with (so a domain or model name may contain ``_``).

    >>> read_output_name("blocksworld_null_claude_noTask_noExample.hddl")
    ('blocksworld', {'tasks': 'noTask', 'visual': 'null', 'model': 'claude', 'example': 'noExample'})
    >>> read_output_name("overcooked_basic_gemini_withExample_withTask.hddl")[1]["tasks"]
    'withTask'
    >>> read_output_name("bw_basic_claude_noTask.hddl")
    'no withExample/noExample word'
    """
    from .config import VISUAL_LEVELS

    stem = Path(name).name
    for suffix in (".hddl", ".pddl"):
        if stem.lower().endswith(suffix):
            stem = stem[: -len(suffix)]
    parts = stem.split("_")
    if any(not p for p in parts):
        return "an empty word between underscores"
    folded = [p.casefold() for p in parts]
    start = 0
    for d in sorted(domains, key=lambda d: -len(d.split("_"))):
        n = len(d.split("_"))
        if [p.casefold() for p in d.split("_")] == folded[:n] and n < len(parts):
            start = n
            break
    vocab: dict[str, tuple[str, dict[str, str]]] = {
        "visual": ("visual level", {v.casefold(): v for v in VISUAL_LEVELS}),
        "tasks": ("withTask/noTask", _TASK_WORDS),
        "example": ("withExample/noExample", _EXAMPLE_WORDS),
    }

    def factor_of(word: str) -> str | None:
        return next((f for f, (_, words) in vocab.items() if word in words), None)

    if start == 0:
        start = next((i for i, w in enumerate(folded) if factor_of(w) is not None), len(parts))
    if start == 0:
        return "no domain name before the factor words"
    found: dict[str, str] = {}
    model: list[int] = []
    for i in range(start, len(parts)):
        f = factor_of(folded[i])
        if f is None:
            model.append(i)
        elif f in found:
            return f"two {vocab[f][0]} words ({found[f]!r} and {parts[i]!r})"
        else:
            found[f] = vocab[f][1][folded[i]]
    for f, (label, _) in vocab.items():
        if f not in found:
            return f"no {label} word" if f != "visual" else (
                "no visual level word (null, " + ", ".join(LEVELS) + ")")
    if not model:
        return "no model name"
    if model != list(range(model[0], model[-1] + 1)):
        return "the model's name is split by factor words"
    return "_".join(parts[:start]), {"tasks": found["tasks"], "visual": found["visual"],
                                     "model": "_".join(parts[i] for i in model),
                                     "example": found["example"]}


def parse_output_name(name: str, domains: Iterable[str] = ()) -> tuple[str, dict[str, str]] | None:
    """:func:`read_output_name`, with ``None`` for a name that encodes no factors.

    >>> parse_output_name("blocksworld_null_claude_noTask_noExample.hddl")
    ('blocksworld', {'tasks': 'noTask', 'visual': 'null', 'model': 'claude', 'example': 'noExample'})
    """
    parsed = read_output_name(name, domains)
    return None if isinstance(parsed, str) else parsed


def discover_domain_files(problem_root: Path) -> tuple[Path | None, Path | None]:
    """The annotated-tasks file and the PDDL domain beside a problem folder, as the study lays
    them out (``<domain>/<name>_domain.pddl``, ``<domain>/<name>_predefined_tasks.pddl``,
    ``<domain>/pddl_problems/<level>/``): each only when exactly one file fits."""
    folders = [problem_root]
    if problem_root.name == "pddl_problems" or any(
            (problem_root / lv).is_dir() for lv in LEVELS):
        folders.append(problem_root.parent)
    for folder in folders:
        files = sorted(p for p in folder.glob("*.pddl") if p.is_file()) if folder.is_dir() else []
        tasks = [p for p in files if "task" in p.name.casefold()]
        domains = [p for p in files if "domain" in p.name.casefold() and p not in tasks]
        if tasks or domains:
            return (tasks[0] if len(tasks) == 1 else None,
                    domains[0] if len(domains) == 1 else None)
    return None, None


class DirEntry(_Model):
    """One generated domain of a folder and its evaluation."""

    file: str
    domain: str
    factors: dict[str, str]
    evaluation: Evaluation


class DirEvaluation(_Model):
    entries: list[DirEntry]
    #: files whose names do not encode the factors, or of domains without problem sets
    skipped: dict[str, str] = Field(default_factory=dict)
    wall: float = 0.0

    def observations(self) -> list[Any]:
        from .stats import Observation

        return [Observation(domain=e.domain, factors=e.factors,
                            n_tasks=e.evaluation.domain.n_tasks,
                            n_methods=e.evaluation.domain.n_methods,
                            success=e.evaluation.success, source=Path(e.file).name,
                            valid=e.evaluation.domain.valid,
                            distance=(e.evaluation.distances if e.evaluation.distance is not None
                                      else {})) for e in self.entries]

    def table(self) -> str:
        rows = [("file", "tasks", "methods", "valid", *(f"{lv}" for lv in LEVELS))]
        for e in self.entries:
            d = e.evaluation.domain
            cells = []
            for lv in LEVELS:
                s = next((x for x in e.evaluation.sets if x.level == lv), None)
                cell = "-" if s is None or s.success_rate is None else f"{s.solved}/{s.counted}"
                if s is not None and s.mean_distance is not None:
                    cell += f" d={s.mean_distance:.1f}"
                cells.append(cell)
            rows.append((Path(e.file).name, str(d.n_tasks), str(d.n_methods),
                         "yes" if d.valid else "no", *cells))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
                         for r in rows)


def evaluate_dir(
    folder: str | Path,
    problems: Mapping[str, Any],
    *,
    tasks: Mapping[str, str | Path] | None = None,
    pddl_domains: Mapping[str, str | Path] | None = None,
    tasks_for: Literal["withTask", "all", "none"] = "withTask",
    out: str | Path | None = None,
    roots: RootsMode = "auto",
    planner: Planner = "embedded",
    timeout: float | None = 60,
    jobs: int | None = None,
    max_nodes: int | None = None,
    memory_mb: int | None = None,
    strict_problems: bool = False,
    executor: Any = None,
    scheduler: str | None = None,
    client: Any = None,
    on_result: Callable[[str, ProblemResult], None] | None = None,
    distance: int | None = None,
    on_start: Callable[[int], None] | None = None,
    clock: Literal["wall", "cpu"] = "wall",
) -> DirEvaluation:
    """Evaluate every generated domain of ``folder`` whose file name encodes the factors.

    ``problems`` maps a domain name (the file names' first part) to its problem sets, ``"*"``
    to the sets of every domain.  ``tasks`` (annotated tasks per domain) go to the goal-problem
    construction of the ``withTask`` domains only (``tasks_for``: ``"all"``, ``"none"``) — the
    domains learned with the pre-defined tasks implement them; the others are evaluated through
    the domain-independent wrapper.  ``pddl_domains`` decide which problems are flawed.  With
    ``out``, journals go to ``out/journal/``, evaluations to ``out/evaluations/<stem>.json`` and
    ``out/observations.json`` feeds ``vision2htn report``; a rerun reuses finished problems.
    ``executor``, ``scheduler`` and ``client``: where the planner runs go, as for
    :func:`evaluate` (all domains' problems share one pool or cluster); so do the limits of
    each problem's planner run (``timeout``, ``max_nodes``, ``memory_mb``, ``clock``).

    >>> ev = evaluate_dir("outputs-sample", {"blocksworld": "planning_files/blocksworld"})  # doctest: +SKIP
    """
    start = time.perf_counter()
    root = Path(folder)
    if not root.is_dir():
        raise EvaluationError(f"{root}: not a folder")
    out_dir = Path(out) if out is not None else None
    tasks = dict(tasks or {})
    pddl_domains = dict(pddl_domains or {})
    skipped: dict[str, str] = {}
    chosen: list[tuple[Path, str, dict[str, str]]] = []
    for f in sorted(root.iterdir(), key=lambda p: _natural_key(p.name)):
        if not f.is_file() or f.suffix.lower() != ".hddl":
            continue
        parsed = read_output_name(f.name, (d for d in problems if d != "*"))
        if isinstance(parsed, str):
            skipped[f.name] = f"the name does not encode the factors ({parsed}): {OUTPUT_NAME_SCHEME}"
            continue
        name, factors = parsed
        if name not in problems and "*" not in problems:
            skipped[f.name] = f"no problem sets given for domain {name!r}"
            continue
        chosen.append((f, name, factors))
    specs: list[EvalSpec] = []
    for f, name, factors in chosen:
        use_tasks = tasks_for == "all" or (tasks_for == "withTask"
                                           and factors["tasks"] == "withTask")
        specs.append(EvalSpec(
            domain=f, problem_sets=problems.get(name, problems.get("*")),
            tasks=(tasks.get(name) or tasks.get("*")) if use_tasks else None,
            pddl_domain=pddl_domains.get(name) or pddl_domains.get("*"),
            out=(out_dir / "journal" / f"{f.stem}.jsonl") if out_dir is not None else None,
        ))

    def progress(i: int, res: ProblemResult) -> None:
        if on_result is not None:
            on_result(chosen[i][0].name, res)

    evs = evaluate_many(specs, roots=roots, planner=planner, timeout=timeout, jobs=jobs,
                        max_nodes=max_nodes, memory_mb=memory_mb,
                        strict_problems=strict_problems, executor=executor,
                        scheduler=scheduler, client=client, on_result=progress,
                        on_start=on_start, distance=distance, clock=clock)
    entries = [DirEntry(file=str(f), domain=name, factors=factors, evaluation=ev)
               for (f, name, factors), ev in zip(chosen, evs, strict=True)]
    result = DirEvaluation(entries=entries, skipped=skipped, wall=time.perf_counter() - start)
    if out_dir is not None:
        for e in entries:
            e.evaluation.write(out_dir / "evaluations" / f"{Path(e.file).stem}.json")
        atomic_write_text(out_dir / "observations.json", json.dumps(
            [o.model_dump(mode="json") for o in result.observations()], indent=1) + "\n")
        atomic_write_text(out_dir / "evaluate-dir.json", result.model_dump_json(
            indent=1, include={"skipped", "wall"}) + "\n")
    return result
