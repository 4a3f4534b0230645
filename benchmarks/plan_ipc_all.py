"""The embedded planner on the whole IPC 2020 set: solved, verified and time per track and domain.

Usage::

    python benchmarks/plan_ipc_all.py [--per-domain N] [--only TEXT] [--timeout 60] [--jobs 2]
                                      [--clock wall|cpu] [--memory-mb 4000] [--max-nodes N]
                                      [--panda-only] [--out RESULTS.json]
    python benchmarks/plan_ipc_all.py --compare OURS.json PANDA.json

The set: every problem of every domain of ``$HDDL_CORPORA/ipc2020`` (default
``../shared/corpora`` beside the checkout), ``total-order/`` and ``partial-order/``, or the first
``--per-domain N`` of each domain in natural file-name order (``p2`` before ``p10``).  A problem
``P.hddl`` is planned over ``P-domain.hddl`` (or ``domain-P.hddl``) when the domain ships one
per problem, else over the domain's ``domain.hddl``.  Problems listed in
``MISSING_LARGE_FILES.txt`` (left out of the corpus for their size) are skipped and counted.

Each problem is one unit of :mod:`vision2htn.executors` (``LocalExecutor``: ``--jobs`` worker
processes, a hard limit per unit of ``--timeout`` + 90 s that kills the worker, a worker that
dies run once more and then reported lost).  ``--clock cpu`` makes ``--timeout`` CPU seconds
of the worker (``hddl.plan(..., clock="cpu")``): on a loaded, shared machine the planner's
verdicts are then the ones an idle machine gives, and the unit's hard limit, which is wall
time, becomes ``LOAD_FACTOR`` times ``--timeout`` + 90 s, so a worker that waits for a core
is not killed before its CPU time is used up.  Problems run by rank: the first problem of
every domain, then the second of every domain, and so on, so a run stopped early has covered
the first k of every domain (plus the next of some), not all of a few domains.  In the worker, the address space is capped at
``--memory-mb`` above the worker's own size (so one huge grounding fails to allocate, reported
``memout``, instead of taking the machine down).  The
worker parses the files, calls ``hddl.plan(domain, problem, timeout=T)``, verifies every plan
with :func:`hddl.verify` and, when ``pandaPIparser`` is on PATH, with
:func:`hddl.backends.panda.verify`; when PANDA's whole chain (``pandaPIparser``,
``pandaPIgrounder``, ``pandaPIengine``) is on PATH it also solves the problem with
:func:`hddl.backends.panda.plan` under the same limit, on the same clock (else that column says
"not installed").
``--max-nodes N`` adds a search budget (``node-limit`` rows, counted with the timeouts); with
``--timeout 0`` there is no deadline, so every verdict is the same on every machine (the test of
this script runs so; PANDA's chain, which has only a clock, then gets 60 s).

Output: a Markdown table per track and domain (tried, solved, verified by ``hddl.verify`` and by
``pandaPIparser``, timeouts, memouts, unsolvable, errors, missing, median and maximum planner time of the
solved problems — in CPU seconds of the planner with ``--clock cpu``, else wall seconds —,
PANDA's chain) and totals.  ``--out`` keeps the rows as JSON, written
atomically after every problem; a second run with the same ``--out`` skips the problems already
in it, so a long run can be interrupted and continued (``--per-domain 2`` after
``--per-domain 1`` runs only the second problems); it must use the same ``--clock`` (rows of
two clocks are not mixed in one table).  Each run record keeps the clock and the load average
when the run started and when it ended.  Exit status 0 when every plan found was
verified by ``hddl.verify`` (and by ``pandaPIparser`` where it gave a verdict).

``--panda-only`` runs PANDA's chain alone (:func:`hddl.backends.panda.plan`, ``pandaPIengine -g
none -H rc2(ff)``), not the embedded planner: the same problems in the same rank order, the same
``--timeout``, the same resumable ``--out`` (rows marked ``"planner": "panda"``; an ``--out`` of
the other planner is refused).  It needs the whole chain on PATH (or ``HDDL_PANDA_*``) and stops
with exit 2 before running anything when a tool is missing.  With ``--clock cpu`` the limit is
the CPU time of the chain's processes added up (each tool under ``RLIMIT_CPU`` of what is left;
a wall-clock guard of 6 x the limit + 30 s against a hang); with ``--clock wall`` one wall-clock
deadline.  Either way a row keeps both the wall time (``time``) and the tools' CPU time
(``cpu_time``).  The tools inherit the worker's address-space cap (``--memory-mb``).  Every plan
PANDA finds is verified by :func:`hddl.verify` and by ``pandaPIparser``.

``--compare OURS.json PANDA.json`` prints, from two result files (the embedded planner's and
``--panda-only``'s), per track and domain: the problems both tried, solved by each, by both, by
one only, and the problems only one of them has tried yet.  A problem counts as solved when its
status is ``solved`` and no verifier refuted the plan.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from _machine import machine

from hddl.planner.limits import CLOCKS as limits_clocks

TRACKS = ("total-order", "partial-order")
#: seconds a unit may run past the planner's own timeout (parsing, verification, PANDA)
SLACK = 90.0
#: with ``--clock cpu``, the unit's wall-clock limit is this many times the CPU limit (plus
#: SLACK): a worker that gets a sixth of a core (a load of 12 on 2 cores) still uses its
#: CPU time up before it is killed
LOAD_FACTOR = 6.0
CLOCKS = tuple(limits_clocks)  # the planner's clocks: "wall", "cpu"
NOT_INSTALLED = "not installed"


def corpus() -> Path:
    env = os.environ.get("HDDL_CORPORA")
    base = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "corpora"
    return base / "ipc2020"


def natural_key(name: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key comparing runs of digits as numbers: ``p2`` before ``p10``.

    >>> sorted(["p10.hddl", "p2.hddl", "p1.hddl"], key=natural_key)
    ['p1.hddl', 'p2.hddl', 'p10.hddl']
    """
    return tuple((0, int(t)) if t.isdigit() else (1, t.lower())
                 for t in re.split(r"(\d+)", name) if t)


def _is_domain_file(name: str) -> bool:
    return name == "domain.hddl" or name.startswith("domain-") or name.endswith("-domain.hddl")


@dataclass(frozen=True, slots=True)
class Problem:
    """One problem of the set: ``key`` is ``track/domain/file``."""

    track: str
    domain_name: str
    domain: Path
    problem: Path
    missing: bool

    @property
    def key(self) -> str:
        return f"{self.track}/{self.domain_name}/{self.problem.name}"


def domain_for(problem: Path) -> Path:
    """The domain file a problem is planned over: its own (``P-domain.hddl``, ``domain-P.hddl``)
    where the domain ships one per problem, else the folder's ``domain.hddl``."""
    folder = problem.parent
    for own in (folder / f"{problem.stem}-domain.hddl", folder / f"domain-{problem.name}"):
        if own.is_file():
            return own
    return folder / "domain.hddl"


def missing_files(root: Path) -> set[str]:
    """The problems left out of the corpus (``track/domain/file`` as in MISSING_LARGE_FILES.txt)."""
    listing = root / "MISSING_LARGE_FILES.txt"
    if not listing.is_file():
        return set()
    return {line.strip() for line in listing.read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.startswith("#")}


def problems(root: Path, per_domain: int | None = None, only: str | None = None) -> list[Problem]:
    """The set in order (track, domain, natural file-name order); the missing ones included
    (``missing=True``) where they fall among the first ``per_domain``."""
    missing = missing_files(root)
    out: list[Problem] = []
    for track in TRACKS:
        base = root / track
        if not base.is_dir():
            continue
        for folder in sorted((p for p in base.iterdir() if p.is_dir()), key=lambda p: natural_key(p.name)):
            names = {p.name for p in folder.glob("*.hddl") if not _is_domain_file(p.name)}
            prefix = f"{track}/{folder.name}/"
            names |= {m[len(prefix):] for m in missing if m.startswith(prefix) and "/" not in m[len(prefix):]}
            chosen = sorted(names, key=natural_key)
            if per_domain is not None:
                chosen = chosen[:per_domain]
            for name in chosen:
                prob = folder / name
                item = Problem(track, folder.name, domain_for(prob), prob, f"{prefix}{name}" in missing
                               and not prob.is_file())
                if only and only not in item.key:
                    continue
                out.append(item)
    return out


# ---------------------------------------------------------------------------------- the worker

_CAPPED = False
#: the address-space cap set in this worker (bytes), None when none could be set
_CAP: int | None = None


def _cap_memory(memory_mb: float) -> None:
    """Cap this worker's address space at its present size plus ``memory_mb`` (once: workers
    are reused and the cap stays)."""
    global _CAPPED, _CAP
    if _CAPPED:
        return
    _CAPPED = True
    try:
        import resource

        size = 0
        with open("/proc/self/statm", encoding="ascii") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        limit = size + int(memory_mb * 1024 * 1024)
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        if soft == resource.RLIM_INFINITY or soft > limit:
            resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
            _CAP = limit
        else:
            _CAP = soft
    except (ImportError, OSError, ValueError):
        pass  # no /proc or no resource module: hddl.plan's own bound still applies


def _vm_peak() -> int | None:
    """This process's peak virtual size in bytes (``VmPeak``), None without /proc."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmPeak:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _failure(exc: BaseException, where: str) -> dict[str, Any]:
    """The status of an exception out of the planner or the verifier: under the address-space
    cap an allocation that fails in C code can surface as a SystemError instead of a
    MemoryError, so a failure with the worker's peak size at the cap is a memout."""
    peak = _vm_peak()
    text = f"{type(exc).__name__}: {exc}"
    at_cap = _CAP is not None and peak is not None and peak >= 0.97 * _CAP
    if isinstance(exc, MemoryError) or at_cap:
        cap = f"{_CAP / 2**20:.0f} MiB" if _CAP is not None else "?"
        return {"status": "memout", "message": f"{where}: {text} (address-space cap {cap})"}
    return {"status": "error", "message": f"{where}: {text}"}


def chain_missing() -> list[str]:
    """The tools of PANDA's chain that are not found (PATH or ``HDDL_PANDA_*``)."""
    from hddl.backends import panda

    found = {"pandaPIparser": panda.find_parser(), "pandaPIgrounder": panda.find_grounder(),
             "pandaPIengine": panda.find_engine()}
    return [name for name, exe in found.items() if exe is None]


def run_panda(job: dict[str, Any]) -> dict[str, Any]:
    """Solve one problem with PANDA's chain alone and verify its plan; the row without its name
    fields.  ``--timeout 0`` (no deadline for the embedded planner) gives PANDA 60 s."""
    import hddl
    from hddl.backends import panda

    domain_path, problem_path = Path(job["domain"]), Path(job["problem"])
    timeout = float(job["timeout"]) if float(job["timeout"]) > 0 else 60.0
    clock = str(job.get("clock") or "wall")
    row: dict[str, Any] = {"planner": "panda", "status": "error", "time": None, "cpu_time": None,
                           "length": None, "verified": None, "panda_verified": None,
                           "message": "", "clock": clock}
    try:
        r = panda.plan(domain_path, problem_path, timeout=timeout, clock=clock)
    except Exception as exc:  # one problem must not take the run down
        row.update(_failure(exc, "panda.plan"))
        return row
    s = r.stats
    row.update(status=r.status.value, time=s.time_total, time_ground=s.time_ground,
               time_search=s.time_search, cpu_time=s.extra.get("cpu_seconds"),
               nodes_generated=s.nodes_generated, search=s.search, message=r.message,
               panda_status=r.status.value, panda_time=s.time_total)
    if r.plan is None:
        return row
    row["length"] = len(r.plan)
    try:
        report = hddl.verify(hddl.parse_domain(domain_path), hddl.parse_problem(problem_path), r.plan)
        row["verified"] = report.ok
        if not report.ok:
            row["verify_message"] = report.to_text(summary=False)[:500]
    except Exception as exc:  # a file our parser rejects, or a verifier failure
        row["verify_message"] = _failure(exc, "hddl.verify")["message"]
    v = panda.verify(domain_path, problem_path, r.plan, timeout=60.0)
    row["panda_verified"] = v.verdict.value
    if v.verdict is not panda.Verdict.VALID:
        row["panda_message"] = v.message
    return row


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Parse, plan and verify one problem (in this process); the row without its name fields."""
    import hddl
    from hddl.backends import panda

    if job.get("memory_mb"):
        _cap_memory(float(job["memory_mb"]))
    if job.get("planner") == "panda":
        return run_panda(job)
    domain_path, problem_path = Path(job["domain"]), Path(job["problem"])
    timeout = float(job["timeout"])
    max_nodes = job.get("max_nodes")
    clock = str(job.get("clock") or "wall")
    row: dict[str, Any] = {"status": "error", "time": None, "time_ground": None, "length": None,
                           "verified": None, "panda_verified": None, "message": "",
                           "clock": clock, "cpu_time": None}
    try:
        t0 = time.perf_counter()
        d = hddl.parse_domain(domain_path)
        p = hddl.parse_problem(problem_path)
        row["time_parse"] = time.perf_counter() - t0
    except hddl.ParseError as exc:
        row["message"] = f"parse: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        return row
    except Exception as exc:  # one problem must not take the run down
        row.update(_failure(exc, "parse"))
        return row
    try:
        # hddl.plan's memory_mb is a budget on top of the memory the worker uses now, so an
        # earlier, larger problem in this reused worker is not charged to this one; the
        # address-space cap stays as the backstop for what the budget does not watch
        # (verification, parsing) — MemoryError -> MEMOUT
        budget = float(job["memory_mb"]) if job.get("memory_mb") else None
        c0 = time.process_time()
        r = hddl.plan(d, p, timeout=timeout if timeout > 0 or not max_nodes else None,
                      memory_mb=budget, max_nodes=max_nodes or None, clock=clock)
        row["cpu_time"] = time.process_time() - c0
    except Exception as exc:
        row.update(_failure(exc, "plan"))
        return row
    s = r.stats
    row.update(status=r.status.value, time=s.time_total, time_ground=s.time_ground,
               search=s.search, nodes=s.nodes_expanded, message=r.message)
    if r.plan is not None:
        row["length"] = len(r.plan)
        try:
            report = hddl.verify(d, p, r.plan)
            row["verified"] = report.ok
            if not report.ok:
                row["verify_message"] = report.to_text(summary=False)[:500]
        except Exception as exc:
            row["verify_message"] = _failure(exc, "hddl.verify")["message"]
        if panda.find_parser() is not None:
            v = panda.verify(domain_path, problem_path, r.plan, timeout=60.0)
            row["panda_verified"] = v.verdict.value
            if v.verdict is not panda.Verdict.VALID:
                row["panda_message"] = v.message
        else:
            row["panda_verified"] = NOT_INSTALLED
    if panda.find_grounder() is not None and panda.find_engine() is not None and panda.find_parser():
        # on the run's clock too: with --clock cpu the chain's summed CPU time is limited
        pr = panda.plan(domain_path, problem_path, timeout=timeout if timeout > 0 else 60.0,
                        clock=clock)
        row["panda_status"] = pr.status.value
        row["panda_time"] = pr.stats.time_total
        row["panda_cpu_time"] = pr.stats.extra.get("cpu_seconds")
    else:
        row["panda_status"] = NOT_INSTALLED
    return row


# ---------------------------------------------------------------------------------- the run


def load_rows(path: Path | None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The rows and run records already in ``--out`` (empty when the file does not exist)."""
    if path is None or not path.is_file():
        return [], []
    data = json.loads(path.read_text(encoding="utf-8"))
    if isinstance(data, list):
        return list(data), []
    return list(data.get("rows", [])), list(data.get("runs", []))


def write_rows(path: Path, rows: list[dict[str, Any]], runs: list[dict[str, Any]]) -> None:
    from hddl.files import atomic_write_text

    ordered = sorted(rows, key=lambda r: (TRACKS.index(r["track"]) if r["track"] in TRACKS else 9,
                                          natural_key(r["domain"]), natural_key(r["file"])))
    atomic_write_text(path, json.dumps({"runs": runs, "rows": ordered}, indent=1) + "\n")


_ERRORS = ("error", "killed", "lost", "failed")


def _time(row: dict[str, Any]) -> float | None:
    """The planner's time on a row in the seconds of the run's clock (CPU or wall)."""
    t = row.get("cpu_time") if row.get("clock") == "cpu" else row.get("time")
    return None if t is None else float(t)


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    tried = [r for r in rows if r["status"] != "missing"]
    solved = [r for r in tried if r["status"] == "solved"]
    times = [t for t in map(_time, solved) if t is not None]
    panda_states = {r.get("panda_status") for r in tried}
    return {
        "tried": len(tried),
        "solved": len(solved),
        "verified": sum(1 for r in solved if r.get("verified") is True),
        "panda_verified": sum(1 for r in solved if r.get("panda_verified") == "valid"),
        "panda_parser": not any(r.get("panda_verified") == NOT_INSTALLED for r in solved),
        "timeouts": sum(1 for r in tried if r["status"] in ("timeout", "node-limit")),
        "unsolvable": sum(1 for r in tried if r["status"] == "unsolvable"),
        "memouts": sum(1 for r in tried if r["status"] == "memout"),
        "errors": sum(1 for r in tried if r["status"] in _ERRORS),
        "missing": sum(1 for r in rows if r["status"] == "missing"),
        "median": statistics.median(times) if times else None,
        "max": max(times) if times else None,
        "panda_solved": (None if panda_states <= {NOT_INSTALLED, None}
                         else sum(1 for r in tried if r.get("panda_status") == "solved")),
    }


def _cell_time(t: float | None) -> str:
    return "-" if t is None else f"{t:.3f}"


def by_domain(rows: list[dict[str, Any]], line: Any) -> list[str]:
    """The table lines of ``rows``: ``line(track, domain, rows_of_it)`` for every domain of
    every track in natural order, then each track's total and the total of both (``bold=True``)."""
    lines: list[str] = []
    for track in TRACKS:
        of_track = [r for r in rows if r["track"] == track]
        if not of_track:
            continue
        for name in sorted({r["domain"] for r in of_track}, key=natural_key):
            lines.append(line(track, name, [r for r in of_track if r["domain"] == name]))
        lines.append(line(track, "all", of_track, bold=True))
    if rows:
        lines.append(line("both", "all", rows, bold=True))
    return lines


def table(rows: list[dict[str, Any]]) -> str:
    """The Markdown table: one line per track and domain, a total per track, a grand total."""
    unit = "CPU s" if any(r.get("clock") == "cpu" for r in rows) else "s"
    head = ("| track | domain | tried | solved | verified (hddl) | verified (pandaPIparser) "
            f"| timeouts | memouts | unsolvable | errors | missing | median {unit} | max {unit} "
            "| PANDA chain solved |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    lines = [head]

    def line(track: str, name: str, part: list[dict[str, Any]], bold: bool = False) -> str:
        s = summarize(part)
        pv = str(s["panda_verified"]) if s["panda_parser"] else NOT_INSTALLED
        pc = NOT_INSTALLED if s["panda_solved"] is None else str(s["panda_solved"])
        cells = [track, name, s["tried"], s["solved"], s["verified"], pv, s["timeouts"],
                 s["memouts"], s["unsolvable"], s["errors"], s["missing"], _cell_time(s["median"]),
                 _cell_time(s["max"]), pc]
        text = [str(c) for c in cells]
        if bold:
            text = [f"**{c}**" if c else c for c in text]
        return "| " + " | ".join(text) + " |"

    lines += by_domain(rows, line)
    return "\n".join(lines)


def unit_limit(timeout: float, max_nodes: int | None, clock: str) -> float:
    """The wall-clock seconds after which a unit's worker is killed: the planner's limit plus
    :data:`SLACK`; a limit in CPU seconds times :data:`LOAD_FACTOR` first (on a loaded machine
    a CPU second takes several wall seconds).  Without a deadline it only guards against a
    hang: the budget at 200 expansions a second (machines do tens of thousands), at least 15
    minutes.

    >>> unit_limit(60, None, "wall"), unit_limit(60, None, "cpu"), unit_limit(0, 10**6, "cpu")
    (150.0, 450.0, 5090.0)
    """
    if timeout <= 0 and max_nodes:
        return max(900.0, max_nodes / 200) + SLACK
    return timeout * (LOAD_FACTOR if clock == "cpu" else 1.0) + SLACK


def by_rank(chosen: list[Problem]) -> list[Problem]:
    """``chosen`` (in :func:`problems` order) reordered by rank in its domain: every domain's
    first problem, then every domain's second, ...; within a rank in the listing's order."""
    rank: dict[tuple[str, str], int] = {}
    ranked: list[tuple[int, int, Problem]] = []
    for i, item in enumerate(chosen):
        k = rank[(item.track, item.domain_name)] = rank.get((item.track, item.domain_name), -1) + 1
        ranked.append((k, i, item))
    return [item for _, _, item in sorted(ranked, key=lambda t: (t[0], t[1]))]


def _problem_row(item: Problem) -> dict[str, Any]:
    return {"key": item.key, "track": item.track, "domain": item.domain_name,
            "file": item.problem.name, "domain_file": item.domain.name}


def run(args: argparse.Namespace, root: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run the chosen problems not already in ``--out``; the rows of the chosen problems and the
    run records."""
    from vision2htn.executors import Outcome, OutcomeKind, Unit
    from vision2htn.executors.local import LocalExecutor

    chosen = problems(root, args.per_domain, args.only)
    planner = "panda" if args.panda_only else "hddl"
    old_rows, runs = load_rows(args.out)
    planners = sorted({str(r.get("planner") or "hddl") for r in old_rows if r["status"] != "missing"}
                      - {planner})
    if planners:
        flag = "without --panda-only" if planners[0] == "hddl" else "with --panda-only"
        raise ValueError(f"its rows were planned by {planners[0]} ({flag}), not {planner}: "
                         "use another --out")
    done = {r["key"]: r for r in old_rows}
    rows = list(old_rows)
    record = {**machine(), "command": " ".join(["python", "benchmarks/plan_ipc_all.py",
                                                 *sys.argv[1:]]) if args.argv is None else
              "main(" + repr(args.argv) + ")", "jobs": args.jobs, "timeout": args.timeout,
              "memory_mb": args.memory_mb, "clock": args.clock, "planner": planner,
              **({"max_nodes": args.max_nodes} if args.max_nodes else {})}
    other = sorted({str(r.get("clock") or "wall") for r in old_rows if r["status"] != "missing"}
                   - {args.clock})
    if other:
        raise ValueError(f"its rows were planned with --clock {other[0]}, not --clock "
                         f"{args.clock}: continue with that clock or use another --out")
    runs.append(record)
    todo: list[Problem] = []
    for item in by_rank(chosen):
        if item.key in done:
            continue
        if item.missing:
            row = {**_problem_row(item), "status": "missing",
                   "message": "listed in MISSING_LARGE_FILES.txt"}
            rows.append(row)
            done[item.key] = row
            continue
        todo.append(item)
    print(f"plan_ipc_all: {len(chosen)} problem(s) chosen, {len(todo)} to run, "
          f"{len(chosen) - len(todo)} already in {args.out or '-'} or missing; load "
          f"{record['load']}", file=sys.stderr, flush=True)
    if args.out:
        write_rows(args.out, rows, runs)
    limit = unit_limit(args.timeout, args.max_nodes, args.clock)
    units = [Unit(index=i, payload={"domain": str(item.domain), "problem": str(item.problem),
                                     "timeout": args.timeout, "memory_mb": args.memory_mb,
                                     "max_nodes": args.max_nodes, "clock": args.clock,
                                     "planner": planner},
                  limit=limit)
             for i, item in enumerate(todo)]

    def on_outcome(unit: Unit[Any], outcome: Outcome[Any]) -> None:
        item = todo[unit.index]
        row = {**_problem_row(item), "clock": args.clock,
               **({"planner": "panda"} if args.panda_only else {})}
        if outcome.kind is OutcomeKind.DONE and isinstance(outcome.value, dict):
            row.update(outcome.value)
        else:
            row.update(status={OutcomeKind.OVERDUE: "killed", OutcomeKind.LOST: "lost"}.get(
                outcome.kind, "failed"), message=outcome.message)
        rows.append(row)
        done[item.key] = row
        ver = {True: "yes", False: "NO", None: "-"}[row.get("verified")]
        t = _cell_time(row.get("time"))
        cpu = _cell_time(row.get("cpu_time"))
        print(f"{item.key}: {row['status']} {t} s (CPU {cpu} s), verified {ver}, "
              f"pandaPIparser {row.get('panda_verified') or '-'}", file=sys.stderr, flush=True)
        if args.out:
            write_rows(args.out, rows, runs)

    try:
        if units:
            with LocalExecutor(workers=args.jobs) as ex:
                ex.run(run_one, units, on_outcome)
    finally:
        # also when the run is stopped (Ctrl-C, SIGTERM): the record says when and at what load
        record["finished"] = machine()["date"]
        record["load_after"] = machine()["load"]
        if args.out:
            write_rows(args.out, rows, runs)
    keys = {item.key for item in chosen}
    return [r for r in rows if r["key"] in keys], runs


# ---------------------------------------------------------------------------------- ours vs PANDA


def _verdict(row: dict[str, Any], panda: bool) -> str | None:
    """A row's verdict for one planner: ``solved`` only when no verifier refuted the plan; None
    when that planner has not run the problem.  PANDA's verdict comes from a ``--panda-only``
    row or from the ``panda_status`` column of a run of both."""
    if row["status"] == "missing":
        return None
    if panda and row.get("planner") != "panda":
        status = row.get("panda_status")
        return None if status in (None, NOT_INSTALLED) else str(status)
    if not panda and row.get("planner") == "panda":
        return None
    status = str(row["status"])
    if status == "solved" and (row.get("verified") is False or row.get("panda_verified") == "invalid"):
        return "refuted"
    return status


def compare_rows(ours: list[dict[str, Any]], theirs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per problem either file has run: its key, track, domain and the verdict of
    each planner (None: not run by it)."""
    merged: dict[str, dict[str, Any]] = {}
    for rows, side in ((ours, "ours"), (theirs, "panda")):
        for r in rows:
            v = _verdict(r, side == "panda")
            if v is None:
                continue
            rec = merged.setdefault(r["key"], {"key": r["key"], "track": r["track"],
                                               "domain": r["domain"], "ours": None, "panda": None})
            rec[side] = v
    return list(merged.values())


def compare_summary(recs: list[dict[str, Any]]) -> dict[str, int]:
    both = [r for r in recs if r["ours"] is not None and r["panda"] is not None]
    ours_ok = {r["key"] for r in both if r["ours"] == "solved"}
    panda_ok = {r["key"] for r in both if r["panda"] == "solved"}
    return {"tried": len(both), "ours": len(ours_ok), "panda": len(panda_ok),
            "both": len(ours_ok & panda_ok), "ours_only": len(ours_ok - panda_ok),
            "panda_only": len(panda_ok - ours_ok),
            "ours_alone": sum(1 for r in recs if r["panda"] is None),
            "panda_alone": sum(1 for r in recs if r["ours"] is None)}


def compare_table(ours: list[dict[str, Any]], theirs: list[dict[str, Any]]) -> str:
    """The Markdown table of the embedded planner against PANDA's chain, per track and domain
    (the problems both have run; those only one has run yet in the last two columns).

    >>> row = lambda f, st, **kw: {"key": "total-order/D/" + f, "track": "total-order",
    ...     "domain": "D", "file": f, "status": st, **kw}
    >>> ours = [row("p1", "solved", verified=True), row("p2", "timeout"), row("p3", "solved")]
    >>> panda = [row("p1", "solved", planner="panda"), row("p2", "solved", planner="panda")]
    >>> print(compare_table(ours, panda).splitlines()[2])
    | total-order | D | 2 | 1 | 2 | 1 | 0 | 1 | 1 | 0 |
    """
    head = ("| track | domain | tried by both | solved by ours | solved by PANDA | by both "
            "| by ours only | by PANDA only | run by ours alone | run by PANDA alone |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    recs = compare_rows(ours, theirs)
    lines = [head]

    def line(track: str, name: str, part: list[dict[str, Any]], bold: bool = False) -> str:
        s = compare_summary(part)
        cells = [track, name, *(str(s[k]) for k in ("tried", "ours", "panda", "both", "ours_only",
                                                     "panda_only", "ours_alone", "panda_alone"))]
        if bold:
            cells = [f"**{c}**" for c in cells]
        return "| " + " | ".join(cells) + " |"

    lines += by_domain(recs, line)
    return "\n".join(lines)


def _limits(runs: list[dict[str, Any]]) -> set[tuple[str, float]]:
    return {(str(r.get("clock") or "wall"), float(r.get("timeout") or 0)) for r in runs}


def compare_main(ours_path: Path, panda_path: Path) -> int:
    """``--compare``: the table of two result files; exit 2 when one cannot be read."""
    for path in (ours_path, panda_path):
        if not path.is_file():
            print(f"plan_ipc_all: --compare: {path}: no such result file", file=sys.stderr)
            return 2
    try:
        ours, ours_runs = load_rows(ours_path)
        theirs, their_runs = load_rows(panda_path)
    except (OSError, ValueError) as exc:
        print(f"plan_ipc_all: --compare: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    mine, other = _limits(ours_runs), _limits(their_runs)
    if mine and other and mine != other:
        # the table is still printed: the reader decides, but is told the limits differ
        print(f"plan_ipc_all: the two files were run with different limits (clock, timeout): "
              f"{sorted(mine)} and {sorted(other)}", file=sys.stderr)
    print(compare_table(ours, theirs))
    return 0


def _stop(signum: int, _frame: object) -> None:
    """SIGTERM as an exit that runs the ``finally`` blocks: the workers are stopped and the
    run record is written."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # run as a script, not from a test
        signal.signal(signal.SIGTERM, _stop)
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--per-domain", type=int, default=None, metavar="N",
                    help="the first N problems of each domain (default: all)")
    ap.add_argument("--only", default=None, help="the problems whose track/domain/file contains TEXT")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds per problem (default 60; 0 with --max-nodes: no deadline)")
    ap.add_argument("--max-nodes", type=int, default=None, metavar="N",
                    help="search budget per problem (planner expansions; node-limit when used up)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--clock", choices=CLOCKS, default="wall",
                    help="what --timeout counts: wall time (default) or the worker's CPU time "
                    "(cpu: verdicts independent of the machine's load)")
    ap.add_argument("--memory-mb", type=float, default=4000.0,
                    help="memory bound per worker in MiB (default 4000; 0: none)")
    ap.add_argument("--out", type=Path, default=None, help="keep the rows as JSON; resume from it")
    ap.add_argument("--panda-only", action="store_true",
                    help="run PANDA's chain (pandaPIparser, pandaPIgrounder, pandaPIengine) alone")
    ap.add_argument("--compare", nargs=2, type=Path, default=None, metavar=("OURS", "PANDA"),
                    help="print the table of two result files (ours, PANDA's) and exit")
    args = ap.parse_args(argv)
    args.argv = argv
    if args.compare:
        return compare_main(*args.compare)
    if args.panda_only and (missing := chain_missing()):
        print(f"plan_ipc_all: --panda-only needs PANDA's whole chain on PATH (or HDDL_PANDA_PARSER, "
              f"HDDL_PANDA_GROUNDER, HDDL_PANDA_ENGINE); not found: {', '.join(missing)}",
              file=sys.stderr)
        return 2
    if args.per_domain is not None and args.per_domain < 1:
        ap.error("--per-domain must be at least 1")
    if args.jobs < 1:
        ap.error("--jobs must be at least 1")
    root = corpus()
    if not root.is_dir():
        print(f"plan_ipc_all: no IPC 2020 corpus at {root} (set HDDL_CORPORA)", file=sys.stderr)
        return 2
    try:
        rows, _ = run(args, root)
    except (OSError, ValueError, KeyError) as exc:
        print(f"plan_ipc_all: {args.out}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    print(table(rows))
    solved = [r for r in rows if r["status"] == "solved"]
    bad = [r for r in solved if r.get("verified") is not True
           or r.get("panda_verified") in ("invalid",)]
    for r in bad:
        print(f"not verified: {r['key']}: {r.get('verify_message') or r.get('panda_message')}",
              file=sys.stderr)
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
