"""The verifier on a deep decomposition chain (issue 18 §2: the IPC 2020 AssemblyHierarchical
depth-5 plan, 25,832 steps under 38,762 decompositions, ran ``hddl.verify`` out of a 4000 MiB
cap): the memory of checking the method preconditions must not grow with the square of the
chain's depth.  The verdict depends on memory only: a chain 10,000 deep is verified in a
process whose address space is capped at 300 MiB above its size (a path set per level, the
cause, held 50 million ids there: gigabytes)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import hddl

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = """(define (domain chain) (:requirements :hierarchy)
  (:task t :parameters ())
  (:method m-rec :parameters () :task (t) :ordered-subtasks (and (a) (t)))
  (:method m-end :parameters () :task (t) :subtasks ())
  (:action a :parameters ()))"""
PROBLEM = "(define (problem c) (:domain chain) (:htn :ordered-subtasks (t)))"


def chain_plan(n: int) -> str:
    """n actions, each under its own decomposition of ``t``, each decomposition the child of
    the one before: a chain n deep."""
    lines = ["==>", *(f"{i} a" for i in range(n)), f"root {n}"]
    lines += [f"{n + k} t -> m-rec {k} {n + k + 1}" for k in range(n)]
    lines += [f"{2 * n} t -> m-end", "<=="]
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(sys.platform != "linux", reason="the address-space cap is read from /proc")
def test_a_deep_chain_is_verified_in_linear_memory() -> None:
    script = textwrap.dedent(f"""
        import os, resource, sys
        sys.path.insert(0, {str(ROOT / "tests")!r})
        import hddl
        from test_verify_deep_chain import DOMAIN, PROBLEM, chain_plan
        d, p = hddl.parse_domain(DOMAIN), hddl.parse_problem(PROBLEM)
        plan = chain_plan(10_000)
        with open("/proc/self/statm") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        resource.setrlimit(resource.RLIMIT_AS, (size + 300 * 2**20, resource.RLIM_INFINITY))
        try:
            print("ok" if hddl.verify(d, p, plan).ok else "rejected")
        except MemoryError:
            print("MemoryError")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=600, cwd=ROOT, check=False)
    assert out.stdout.strip() == "ok", out.stdout + out.stderr


def test_a_cycle_in_a_deep_chain_is_reported() -> None:
    d, p = hddl.parse_domain(DOMAIN), hddl.parse_problem(PROBLEM)
    n = 1000
    plan = chain_plan(n)
    assert hddl.verify(d, p, plan).ok
    # the last decomposition points back into the chain: reported, not walked forever
    cyclic = plan.replace(f"{2 * n - 1} t -> m-rec {n - 1} {2 * n}",
                          f"{2 * n - 1} t -> m-rec {n - 1} {n}")
    assert not hddl.verify(d, p, cyclic).ok
