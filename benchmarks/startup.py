"""Start-up speed as whole processes: ``hddl --help``, ``import hddl``, ``hddl check``,
building the Lark parser, ``vision2htn --help`` and ``hddl plan`` on the 27-problem IPC 2020
sample, with PANDA's chain beside where its binaries are on PATH.

Usage::

    python benchmarks/startup.py [--repeat 5] [--timeout 60] [--only TEXT] [--skip-plan]
                                 [--no-bytecode] [--out RESULTS.json]

Every figure is the median of ``--repeat`` runs of a fresh process (``subprocess.run``, no
shell, a time limit on each), after one warm-up run that is not counted.  Rows:

- ``python -c pass`` — the interpreter alone, the floor under every other row;
- ``import hddl`` — the whole process, and the import's own time measured inside a fresh process
  (``time.perf_counter`` around the statement, so interpreter start-up is excluded); the same
  for ``import hddl.ast`` (the AST's classes, which ``import hddl`` no longer loads);
- ``hddl --help``, ``vision2htn --help`` (the console scripts beside this Python),
  ``hddl check`` on a 10 KB domain (IPC 2020 ``partial-order/Rover/domain.hddl``, 9.9 KB);
- ``lark_parser()`` — the process-wide Lark parser in a fresh process
  (:func:`hddl.parsing.core.lark_parser`: read from Lark's cache; the import of Lark, which only
  this needs now, included), reported on its own; ``parser()`` — the process-wide parser as every command gets it
  (:func:`hddl.parsing.core.parser`: the plain tables read from the cache, no Lark);
- ``hddl plan D P --timeout T`` on each problem of :mod:`plan_ipc`'s sample (3 problems of each
  of 9 domains) and, where ``pandaPIparser``, ``pandaPIgrounder`` and ``pandaPIengine`` are all
  on PATH, PANDA's chain on the same problem (:func:`hddl.backends.panda.plan`, the wall-clock
  time of its tool processes); else that column says "not available".

The interpreter's ``site`` runs every ``.pth`` file of site-packages at start-up (on some machines
one imports ``certifi``, not ours); the rows marked ``-S`` run the same command with ``python -S``
and the normal ``sys.path`` passed in ``PYTHONPATH``, so they show the cost without ``site``
(``python -S -c pass``, ``import hddl``, ``hddl --help``, ``hddl check``).

Every row also gives the median CPU time (user + system) of its processes, from
``resource.getrusage(RUSAGE_CHILDREN)``: on a shared machine it moves less with the load than
the wall time the goals are stated in.

Bytecode: by default the children may write and read ``.pyc`` files (in a temporary
``PYTHONPYCACHEPREFIX`` that the warm-up run fills), as an installed package does;
``--no-bytecode`` sets ``PYTHONDONTWRITEBYTECODE=1`` instead, so every module of the project is
compiled from source in every process (how the figures of issue 18 were taken).

The script prints Markdown tables and the goals of issue 18 with a verdict each; ``--out``
writes everything as JSON (atomically).  Exit status 0 when every command ran as expected.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import machine
from plan_ipc import corpus, problems

NOT_AVAILABLE = "not available"
#: the 10 KB domain of the ``hddl check`` row, relative to the IPC 2020 corpus
CHECK_DOMAIN = "partial-order/Rover/domain.hddl"
#: issue 18's goals, seconds
GOAL_HELP = 0.1
GOAL_IMPORT = 0.05
GOAL_CHECK = 0.25
GOAL_PLAN_MEDIAN = 0.3
GOAL_PANDA_RATIO = 3.0
PANDA_RATIO_FROM = 1.0

IMPORT_TIMER = (
    "import time, sys\n"
    "t = time.perf_counter()\n"
    "import {module}\n"
    "sys.stdout.write(repr(time.perf_counter() - t))\n"
)
PARSER_TIMER = (
    "import time, sys\n"
    "import hddl.parsing.core as core\n"
    "t = time.perf_counter()\n"
    "core.{function}()\n"
    "sys.stdout.write(repr(time.perf_counter() - t))\n"
)
CLI = "import sys\nfrom {module} import main\nsys.exit(main())\n"


@dataclass
class Measure:
    """One row: a command run ``len(times)`` times (seconds each)."""

    name: str
    argv: list[str]
    times: list[float] = field(default_factory=list)
    #: what the process itself printed as its time (in-process timers), when it prints one
    inner: list[float] = field(default_factory=list)
    returncodes: list[int | None] = field(default_factory=list)
    error: str = ""
    #: CPU seconds (user + system) of each counted run
    cpu: list[float] = field(default_factory=list)

    @property
    def median(self) -> float | None:
        return statistics.median(self.times) if self.times else None

    @property
    def inner_median(self) -> float | None:
        return statistics.median(self.inner) if self.inner else None

    @property
    def cpu_median(self) -> float | None:
        return statistics.median(self.cpu) if self.cpu else None

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "argv": self.argv, "times": self.times, "median": self.median,
                "inner": self.inner, "inner_median": self.inner_median, "cpu": self.cpu,
                "cpu_median": self.cpu_median, "returncodes": self.returncodes, "error": self.error}


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_timed(argv: Sequence[str], env: dict[str, str], timeout: float,
              cwd: Path) -> tuple[float, int | None, str, float]:
    """Run `argv` once: (wall seconds, exit status or None when killed at `timeout`, stdout,
    CPU seconds of the process)."""
    c0 = _children_cpu()
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(list(argv), env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return time.perf_counter() - t0, None, "", 0.0
    return time.perf_counter() - t0, proc.returncode, proc.stdout, _children_cpu() - c0


def measure(name: str, argv: Sequence[str], *, env: dict[str, str], cwd: Path, repeat: int,
            timeout: float, ok: frozenset[int] = frozenset({0}), inner: bool = False) -> Measure:
    """Median-of-`repeat` timing of `argv` after one uncounted warm-up run.  A run that is
    killed or exits outside `ok` ends the row with an error (its times so far kept)."""
    m = Measure(name, list(argv))
    for i in range(repeat + 1):
        seconds, rc, out, cpu = run_timed(argv, env, timeout, cwd)
        if rc is None or rc not in ok:
            m.error = f"killed after {timeout:g} s" if rc is None else f"exit status {rc}"
            m.returncodes.append(rc)
            break
        if i == 0:
            continue  # warm-up: fills the bytecode cache and the OS file cache
        m.times.append(seconds)
        m.cpu.append(cpu)
        m.returncodes.append(rc)
        if inner:
            try:
                m.inner.append(float(out.strip()))
            except ValueError:
                m.error = f"no time printed: {out.strip()[:80]!r}"
                break
    return m


def child_env(no_bytecode: bool, pycache: Path) -> dict[str, str]:
    env = dict(os.environ)
    if no_bytecode:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env.pop("PYTHONPYCACHEPREFIX", None)
    else:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def no_site_env(env: dict[str, str]) -> dict[str, str]:
    """The environment for ``python -S``: this interpreter's ``sys.path`` (what ``site`` and the
    ``.pth`` files of site-packages made it) in ``PYTHONPATH``."""
    out = dict(env)
    out["PYTHONPATH"] = os.pathsep.join(p for p in sys.path[1:] if p)
    return out


def script(name: str) -> list[str]:
    """The console script `name` installed beside this Python, else the same entry point run
    with ``python -c`` (what the script does)."""
    beside = Path(sys.executable).parent / name
    if beside.is_file():
        return [str(beside)]
    return [sys.executable, "-c", CLI.format(module=f"{name}.cli")]


def panda_chain_available() -> bool:
    return all(shutil.which(t) for t in ("pandaPIparser", "pandaPIgrounder", "pandaPIengine"))


def panda_chain(domain: Path, problem: Path, repeat: int, timeout: float) -> dict[str, Any]:
    """PANDA's chain on one problem: median wall time of `repeat` runs (after a warm-up)."""
    from hddl.backends import panda

    times: list[float] = []
    status = ""
    for i in range(repeat + 1):
        r = panda.plan(domain, problem, timeout=timeout)
        status = r.status.value
        if status != "solved":
            break
        if i:
            times.append(r.stats.time_total)
    return {"status": status, "times": times, "median": statistics.median(times) if times else None}


def _s(t: float | None) -> str:
    return "-" if t is None else f"{t:.3f}"


def _verdict(value: float | None, goal: float) -> str:
    if value is None:
        return "not measured"
    return "met" if value <= goal else "NOT met"


def startup_rows(args: argparse.Namespace, env: dict[str, str], cwd: Path) -> list[Measure]:
    py = sys.executable
    bare = no_site_env(env)
    common: dict[str, Any] = {"cwd": cwd, "repeat": args.repeat, "timeout": 60.0}
    rows = [
        measure("python -c pass", [py, "-c", "pass"], env=env, **common),
        measure("python -S -c pass", [py, "-S", "-c", "pass"], env=bare, **common),
        measure("import hddl", [py, "-c", IMPORT_TIMER.format(module="hddl")], env=env, inner=True, **common),
        measure("import hddl (-S)", [py, "-S", "-c", IMPORT_TIMER.format(module="hddl")], env=bare,
                inner=True, **common),
        measure("import hddl.ast", [py, "-c", IMPORT_TIMER.format(module="hddl.ast")], env=env,
                inner=True, **common),
        measure("hddl --help", [*script("hddl"), "--help"], env=env, **common),
        measure("hddl --help (-S)", [py, "-S", "-c", CLI.format(module="hddl.cli"), "--help"],
                env=bare, **common),
        measure("vision2htn --help", [*script("vision2htn"), "--help"], env=env, **common),
        measure("lark_parser()", [py, "-c", PARSER_TIMER.format(function="lark_parser")], env=env,
                inner=True, **common),
    ]
    check = corpus().resolve() / CHECK_DOMAIN
    if check.is_file():
        # exit 1 is "findings" (this domain has warnings only, but a stricter validator may say more)
        name = f"hddl check {CHECK_DOMAIN} ({check.stat().st_size / 1000:.1f} KB)"
        rows.append(measure(name, [*script("hddl"), "check", str(check)], env=env, ok=frozenset({0, 1}),
                            **common))
        rows.append(measure(f"{name} (-S)", [py, "-S", "-c", CLI.format(module="hddl.cli"), "check", str(check)],
                            env=bare, ok=frozenset({0, 1}), **common))
    else:
        rows.append(Measure(f"hddl check {CHECK_DOMAIN}", [], error=f"no file {check}"))
    rows.append(measure("parser()", [py, "-c", PARSER_TIMER.format(function="parser")], env=env, inner=True,
                        **common))
    return rows


def plan_rows(args: argparse.Namespace, env: dict[str, str], cwd: Path, root: Path) -> list[dict[str, Any]]:
    hddl_cmd = script("hddl")
    chain = panda_chain_available()
    out: list[dict[str, Any]] = []
    for domain, problem in problems(root):
        name = str(problem.relative_to(root))
        if args.only and args.only not in name:
            continue
        m = measure(name, [*hddl_cmd, "plan", str(domain), str(problem), "--timeout", f"{args.timeout:g}"],
                    env=env, cwd=cwd, repeat=args.repeat, timeout=args.timeout + 30)
        row: dict[str, Any] = {"problem": name, "hddl": m.as_dict()}
        row["panda"] = (panda_chain(domain, problem, args.repeat, args.timeout) if chain
                        else {"status": NOT_AVAILABLE, "times": [], "median": None})
        h, p = m.median, row["panda"]["median"]
        row["ratio"] = h / p if h is not None and p else None
        out.append(row)
        print(f"  {name}: hddl {_s(h)} s {m.error}; PANDA {row['panda']['status']} {_s(p)}",
              file=sys.stderr, flush=True)
    return out


def report(info: dict[str, Any], rows: list[Measure], plans: list[dict[str, Any]]) -> tuple[str, bool]:
    """The Markdown tables and goals; the flag says every command ran as expected."""
    ok = all(not m.error for m in rows) and all(not p["hddl"]["error"] for p in plans)
    lines = [f"{info['date']}; {info['machine']}; load average {info.get('load')} at the start, "
             f"{info.get('load_end')} at the end; median of {info['repeat']} fresh processes; "
             f"bytecode {'not cached' if info['no_bytecode'] else 'cached'}.", "",
             "| command | median (s) | CPU median (s) | in-process (s) | runs (s) |", "|---|---:|---:|---:|---|"]
    for m in rows:
        runs = ", ".join(f"{t:.3f}" for t in m.times) + (f" — {m.error}" if m.error else "")
        lines.append(f"| `{m.name}` | {_s(m.median)} | {_s(m.cpu_median)} | {_s(m.inner_median)} | {runs} |")
    by = {m.name: m for m in rows}
    checks = [m for m in rows if m.name.startswith("hddl check")]
    check_row = checks[0] if checks else Measure("hddl check", [])
    check_bare = checks[1] if len(checks) > 1 else Measure("hddl check (-S)", [])
    goals = [("`hddl --help` ≤ 0.1 s", by["hddl --help"].median, GOAL_HELP),
             ("`hddl --help` ≤ 0.1 s, without site (-S)", by["hddl --help (-S)"].median, GOAL_HELP),
             ("`import hddl` ≤ 50 ms, whole process", by["import hddl"].median, GOAL_IMPORT),
             ("`import hddl` ≤ 50 ms, whole process without site (-S)", by["import hddl (-S)"].median, GOAL_IMPORT),
             ("`import hddl` ≤ 50 ms, the import itself", by["import hddl"].inner_median, GOAL_IMPORT),
             ("`hddl check` on 10 KB ≤ 0.25 s", check_row.median, GOAL_CHECK),
             ("`hddl check` on 10 KB ≤ 0.25 s, without site (-S)", check_bare.median, GOAL_CHECK)]
    if plans:
        chain = any(p["panda"]["status"] != NOT_AVAILABLE for p in plans)
        lines += ["", "| problem | `hddl plan` median (s) | CPU median (s) | runs (s) | PANDA's chain median (s) | ratio |",
                  "|---|---:|---:|---|---:|---:|"]
        for p in plans:
            h = p["hddl"]
            runs = ", ".join(f"{t:.3f}" for t in h["times"]) + (f" — {h['error']}" if h["error"] else "")
            pm = p["panda"]
            pc = _s(pm["median"]) if pm["median"] is not None else pm["status"]
            ratio = f"{p['ratio']:.1f}×" if p["ratio"] is not None else "-"
            lines.append(f"| {p['problem']} | {_s(h['median'])} | {_s(h['cpu_median'])} | {runs} | {pc} | {ratio} |")
        medians = [p["hddl"]["median"] for p in plans if p["hddl"]["median"] is not None]
        overall = statistics.median(medians) if len(medians) == len(plans) else None
        goals.append((f"`hddl plan` median over the {len(plans)} problems ≤ 0.3 s", overall, GOAL_PLAN_MEDIAN))
        slow = [p for p in plans if (p["panda"]["median"] or 0) >= PANDA_RATIO_FROM]
        cpus = [p["hddl"]["cpu_median"] for p in plans if p["hddl"]["cpu_median"] is not None]
        lines += ["", f"`hddl plan` solved {len(medians)} of {len(plans)}; per-problem medians: "
                  + (f"median {statistics.median(medians):.3f} s, max {max(medians):.3f} s" if medians else "-")
                  + (f"; CPU: median {statistics.median(cpus):.3f} s, max {max(cpus):.3f} s" if cpus else "")]
        if not chain:
            ratio_verdict = f"{NOT_AVAILABLE} (PANDA's grounder and engine are not on PATH)"
        elif not slow:
            ratio_verdict = "met (no problem where PANDA's chain takes ≥ 1 s)"
        else:
            worst = max((p["ratio"] or float("inf")) for p in slow)
            ratio_verdict = f"{'met' if worst <= GOAL_PANDA_RATIO else 'NOT met'} (worst {worst:.1f}× over {len(slow)} problems)"
    lines += ["", "| goal (issue 18) | measured (s) | verdict |", "|---|---:|---|"]
    for text, value, goal in goals:
        lines.append(f"| {text} | {_s(value)} | {_verdict(value, goal)} |")
    if plans:
        lines.append(f"| `hddl plan` ≤ 3× PANDA's chain where it takes ≥ 1 s | - | {ratio_verdict} |")
    return "\n".join(lines), ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per command (after one warm-up)")
    ap.add_argument("--timeout", type=float, default=60.0, help="hddl plan --timeout, and PANDA's limit")
    ap.add_argument("--only", default=None, help="plan only the problems whose path contains TEXT")
    ap.add_argument("--skip-plan", action="store_true", help="leave out the 27 plan problems")
    ap.add_argument("--no-bytecode", action="store_true", help="PYTHONDONTWRITEBYTECODE=1 in the children")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    root = corpus().resolve()  # the children run in an empty directory: a relative HDDL_CORPORA must not depend on it
    if not root.is_dir():
        print(f"startup: no IPC 2020 corpus at {root} (set HDDL_CORPORA)", file=sys.stderr)
        return 2
    info = machine()
    info.update(repeat=args.repeat, no_bytecode=args.no_bytecode, python=sys.executable)
    with tempfile.TemporaryDirectory(prefix="hddl-startup-") as tmp:
        cwd = Path(tmp) / "cwd"  # an empty working directory: nothing of the checkout on sys.path
        cwd.mkdir()
        env = child_env(args.no_bytecode, Path(tmp) / "pycache")
        rows = startup_rows(args, env, cwd)
        plans = [] if args.skip_plan else plan_rows(args, env, cwd, root)
    try:
        info["load_end"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        info["load_end"] = None
    text, ok = report(info, rows, plans)
    print(text)
    if args.out:
        from hddl.files import atomic_write_text

        data = {"info": info, "rows": [m.as_dict() for m in rows], "plans": plans}
        atomic_write_text(args.out, json.dumps(data, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
