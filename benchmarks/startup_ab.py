"""Start-up before and after a change, interleaved: each whole-process command of
``benchmarks/startup.py`` run alternately from an exported tree (before) and from this checkout
(after), so that both see the same load on a shared machine.

Usage::

    git archive REV hddl grammars vision2htn | tar -x -C BEFORE
    python benchmarks/startup_ab.py BEFORE [--rounds 5] [--skip-plan] [--only TEXT] [--out FILE]

Commands: ``python -c pass`` (the floor, run in every round too), ``import hddl``, ``hddl --help``,
``hddl check`` on the 10 KB domain (with and without ``site``) and, unless ``--skip-plan``,
``hddl plan D P`` on each problem of :mod:`plan_ipc`'s sample.  "Before" runs with ``PYTHONPATH``
set to ``BEFORE``, "after" with this checkout; each round runs every command once from each tree
(the order swapped from one round to the next), after one warm-up round that is not counted.  Both
trees get cached bytecode (a temporary ``PYTHONPYCACHEPREFIX``) and one temporary per-user cache
directory (``XDG_CACHE_HOME``) that the warm-up fills, as a user's machine has them.

The script prints a Markdown table of the median wall and CPU (user + system) seconds of each;
``--out`` writes them as JSON (atomically).  Exit status 0 when every command ran as expected.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import machine
from plan_ipc import corpus, problems
from startup import CHECK_DOMAIN, CLI, IMPORT_TIMER, child_env, no_site_env, run_timed

ROOT = Path(__file__).resolve().parent.parent


def commands(args: argparse.Namespace, root: Path) -> list[tuple[str, list[str], bool, frozenset[int]]]:
    """(name, argv after the interpreter, without site, accepted exit statuses) of each row."""
    hddl = ["-c", CLI.format(module="hddl.cli")]
    check = str(root / CHECK_DOMAIN)
    rows = [("python -c pass", ["-c", "pass"], False, frozenset({0})),
            ("import hddl", ["-c", IMPORT_TIMER.format(module="hddl")], False, frozenset({0})),
            ("hddl --help", [*hddl, "--help"], False, frozenset({0})),
            (f"hddl check {CHECK_DOMAIN}", [*hddl, "check", check], False, frozenset({0, 1})),
            (f"hddl check {CHECK_DOMAIN} (-S)", ["-S", *hddl, "check", check], True, frozenset({0, 1}))]
    if not args.skip_plan:
        for domain, problem in problems(root):
            name = str(problem.relative_to(root))
            if args.only and args.only not in name:
                continue
            rows.append((f"hddl plan {name}", [*hddl, "plan", str(domain), str(problem), "--timeout", "60"],
                         False, frozenset({0})))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="an exported tree holding the package 'hddl' (before)")
    ap.add_argument("--rounds", type=int, default=5, help="counted rounds (after one warm-up)")
    ap.add_argument("--skip-plan", action="store_true", help="leave out the plan problems")
    ap.add_argument("--only", default=None, help="plan only the problems whose path contains TEXT")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = ap.parse_args(argv)
    before = args.before.resolve()
    if not (before / "hddl" / "__init__.py").is_file():
        ap.error(f"{before} holds no package 'hddl' (export one with git archive)")
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    root = corpus().resolve()
    if not root.is_dir():
        print(f"startup_ab: no IPC 2020 corpus at {root} (set HDDL_CORPORA)", file=sys.stderr)
        return 2
    info = machine()
    info.update(rounds=args.rounds, before=str(before))
    py = sys.executable
    rows = commands(args, root)
    got: dict[str, dict[str, list[tuple[float, float]]]] = {n: {"before": [], "after": []} for n, *_ in rows}
    errors: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="hddl-startup-ab-") as tmp:
        cwd = Path(tmp) / "cwd"
        cwd.mkdir()
        after_env = child_env(False, Path(tmp) / "pycache")
        after_env["XDG_CACHE_HOME"] = str(Path(tmp) / "xdg")
        after_env.pop("HDDL_NO_PARSER_CACHE", None)
        after_env.pop("PYTHONPATH", None)
        before_env = {**after_env, "PYTHONPATH": str(before)}
        # -S: the same sys.path as with site, the before tree first for "before"
        bare = no_site_env(after_env)
        bare_paths = [p for p in bare["PYTHONPATH"].split(os.pathsep) if Path(p).resolve() != ROOT]
        envs = {("before", False): before_env, ("after", False): after_env,
                ("before", True): {**bare, "PYTHONPATH": os.pathsep.join([str(before), *bare_paths])},
                ("after", True): {**bare, "PYTHONPATH": os.pathsep.join([str(ROOT), *bare_paths])}}
        for r in range(args.rounds + 1):
            order = ("before", "after") if r % 2 == 0 else ("after", "before")
            for name, cmd, no_site, ok in rows:
                for which in order:
                    seconds, rc, _out, cpu = run_timed([py, *cmd], envs[(which, no_site)], 120.0, cwd)
                    if rc is None or rc not in ok:
                        errors.setdefault(name, f"{which}: " + ("killed" if rc is None else f"exit status {rc}"))
                    elif r:
                        got[name][which].append((seconds, cpu))
            print(f"  round {r} done" + (" (warm-up)" if r == 0 else ""), file=sys.stderr, flush=True)
    try:
        info["load_end"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        info["load_end"] = None

    def med(xs: list[tuple[float, float]], i: int) -> float | None:
        return statistics.median(x[i] for x in xs) if xs else None

    def s(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"

    lines = [f"{info['date']}; {info['machine']}; load average {info.get('load')} at the start, "
             f"{info.get('load_end')} at the end; {args.rounds} interleaved rounds; bytecode cached.", "",
             "| command | before wall (s) | after wall (s) | before CPU (s) | after CPU (s) |",
             "|---|---:|---:|---:|---:|"]
    out: list[dict[str, Any]] = []
    for name, *_ in rows:
        b, a = got[name]["before"], got[name]["after"]
        lines.append(f"| `{name}` | {s(med(b, 0))} | {s(med(a, 0))} | {s(med(b, 1))} | {s(med(a, 1))} |"
                     + (f" {errors[name]}" if name in errors else ""))
        out.append({"name": name, "before": b, "after": a, "error": errors.get(name, "")})
    plans = [n for n, *_ in rows if n.startswith("hddl plan ")]
    if plans:
        summary = []
        for which in ("before", "after"):
            walls = [w for n in plans if (w := med(got[n][which], 0)) is not None]
            cpus = [c for n in plans if (c := med(got[n][which], 1)) is not None]
            if len(walls) == len(plans):
                summary.append(f"{which}: median over the {len(plans)} problems {statistics.median(walls):.3f} s wall "
                               f"(max {max(walls):.3f}), {statistics.median(cpus):.3f} s CPU")
        lines += ["", "`hddl plan` — " + "; ".join(summary)]
    print("\n".join(lines))
    if args.out:
        from hddl.files import atomic_write_text

        atomic_write_text(args.out, json.dumps({"info": info, "rows": out}, indent=2))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
