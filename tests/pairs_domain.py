"""The planner fixtures' pairs domain (root tasks stack two high at most), wrapped for a PDDL
Blocksworld problem: shared by the tabled-search and wrapper tests."""

from __future__ import annotations

import itertools
from pathlib import Path

import hddl

FIX = Path(__file__).parent / "fixtures" / "planner"


def pairs(blocks: list[str], towers: list[list[str]], goal: str) -> tuple[hddl.Domain, hddl.Problem]:
    """The pairs domain wrapped for a PDDL problem over ``blocks`` whose initial towers are
    ``towers`` (bottom first) and whose goal is the conjunction ``goal``."""
    facts: list[str] = []
    for tower in towers:
        facts.append(f"(on-table {tower[0]})")
        facts += [f"(on {up} {down})" for down, up in itertools.pairwise(tower)]
        facts.append(f"(clear {tower[-1]})")
    pddl = (
        f"(define (problem q) (:domain pairs) (:objects {' '.join(blocks)} - block)"
        f" (:init {' '.join(facts)}) (:goal (and {goal})))"
    )
    domain = hddl.parse_domain(FIX / "pairs-domain.hddl")
    return hddl.goal_domain_and_problem(domain, pddl, roots="marked")
