"""Grounding where one method-grounding direction explodes: the patterns of the IPC 2020
Minecraft and Freecell domains, rebuilt small, so the fix is guarded without the corpus.

Every verdict is a count (methods, grounding steps), never a wall clock."""

from __future__ import annotations

import time

import hddl
from hddl.planner.grounding import GroundError, GroundModel, ground
from hddl.planner.limits import Limits
from tests.conftest import require_corpora

# Minecraft-Regular's pattern: a task whose parameters the initial network fixes, decomposed
# into independent subtasks; bottom-up, its method is the cross product of their instances.
CROSS = """
(define (domain cross) (:requirements :typing :hierarchy)
  (:types loc)
  (:predicates (built ?l - loc))
  (:task house :parameters (?a ?b ?c ?d - loc))
  (:task wall :parameters (?a - loc))
  (:method m-house :parameters (?a ?b ?c ?d - loc) :task (house ?a ?b ?c ?d)
    :ordered-subtasks (and (wall ?a) (wall ?b) (wall ?c) (wall ?d)))
  (:method m-wall :parameters (?a - loc) :task (wall ?a) :ordered-subtasks (build ?a))
  (:action build :parameters (?a - loc) :precondition () :effect (built ?a)))
"""


def _cross_problem(n: int) -> hddl.ast.Problem:
    locs = " ".join(f"l{i}" for i in range(n))
    return hddl.parse_problem(
        f"(define (problem q) (:domain cross) (:objects {locs} - loc)"
        " (:htn :ordered-subtasks (house l0 l1 l2 l3)) (:init))"
    )


def test_a_bottom_up_cross_product_stops_at_its_budget_not_after_it_is_built() -> None:
    """30 locations: the bottom-up join of m-house has 30**4 = 810,000 rows.  Before the join
    had a row cap it built them all (Minecraft-Regular: MEMOUT at 4 GB) before the method
    budget was looked at; now it stops at the budget and grounds top-down."""
    d = hddl.parse_domain(CROSS)
    lim = Limits()
    g = ground(d, _cross_problem(30), bottom_up_limit=1_000, limits=lim)
    assert g.stats["method_grounding"] == "top-down"
    assert g.stats["raw_methods"] == 6  # the top, one house, four walls
    assert sorted(m.name for m in g.methods) == ["__top", "m-house"] + ["m-wall"] * 4
    # building the 810,000 rows alone would count as many steps
    assert lim.steps < 20_000, lim.steps


# Freecell's pattern: variables that only a compound subtask binds (top-down enumerates them
# over their types), a head variable that no subtask binds (bottom-up enumerates it).
FREE = """
(define (domain free) (:requirements :typing :hierarchy :method-preconditions)
  (:types card num)
  (:predicates (succ ?a ?b - num) (free ?c - card) (at ?c - card ?n - num))
  (:task achieve :parameters (?n - num))
  (:task do :parameters (?c - card ?n1 ?n2 - num))
  (:method m-achieve :parameters (?n - num ?c - card ?n1 ?n2 - num) :task (achieve ?n)
    :ordered-subtasks (do ?c ?n1 ?n2))
  (:method m-do :parameters (?c - card ?n1 ?n2 - num) :task (do ?c ?n1 ?n2)
    :precondition (succ ?n1 ?n2) :ordered-subtasks (move ?c ?n1 ?n2))
  (:action move :parameters (?c - card ?n1 ?n2 - num)
    :precondition (and (free ?c) (succ ?n1 ?n2)) :effect (at ?c ?n2)))
"""


def _free_problem() -> hddl.ast.Problem:
    cards = " ".join(f"c{i}" for i in range(10))
    nums = " ".join(f"n{i}" for i in range(10))
    succ = " ".join(f"(succ n{i} n{i + 1})" for i in range(9))
    return hddl.parse_problem(
        f"(define (problem q) (:domain free) (:objects {cards} - card {nums} - num)"
        f" (:htn :ordered-subtasks (achieve n0)) (:init (free c0) {succ}))"
    )


def _shape(g: GroundModel) -> set[tuple[str, str, tuple[str, ...]]]:
    return {(m.name, g.task_name(m.task), tuple(g.task_name(s) for s in m.subtasks))
            for m in g.methods}


def test_bottom_up_methods_are_cut_to_what_the_initial_network_reaches() -> None:
    """Bottom-up: m-do 9 (one free card, nine successor pairs), m-achieve 10 x 9 (its head
    variable over every number), the top 1 = 100; the initial network needs achieve n0 only,
    so 9 + 9 + 1 = 19 survive before the model is built."""
    g = ground(hddl.parse_domain(FREE), _free_problem())
    assert g.stats["method_grounding"] == "bottom-up"
    assert g.stats["raw_methods"] == 19
    assert len(g.methods) == 19


def test_when_top_down_explodes_too_bottom_up_is_tried_again_to_the_full_budget() -> None:
    """Top-down enumerates m-achieve's card and numbers over their types: 1 + 10 x 10 x 10
    + 9 = 1,010 methods.  With bottom-up over its first budget (100 > 50) and top-down over
    its own (1,010 > 500), the grounder used to fail (or ground all 1,010); now bottom-up runs
    again with the whole method budget and gives the same pruned model as either direction."""
    d, p = hddl.parse_domain(FREE), _free_problem()
    down = ground(d, p, bottom_up_limit=0)
    assert down.stats["method_grounding"] == "top-down"
    assert down.stats["raw_methods"] == 1_010
    staged = ground(d, p, bottom_up_limit=50, top_down_limit=500, max_methods=10_000)
    assert staged.stats["method_grounding"] == "bottom-up"
    assert staged.stats["raw_methods"] == 19
    assert _shape(staged) == _shape(down) == _shape(ground(d, p))


def test_past_every_budget_the_error_names_the_whole_budget() -> None:
    d, p = hddl.parse_domain(FREE), _free_problem()
    try:
        ground(d, p, bottom_up_limit=50, top_down_limit=500, max_methods=60)
    except GroundError as exc:
        assert "more than 60 methods" in str(exc)
    else:  # pragma: no cover - the assertion's message
        raise AssertionError("no GroundError")


def test_minecraft_regular_grounds_top_down() -> None:
    """IPC 2020 Minecraft-Regular p-003-003-003-003 (before: MEMOUT at 4 GB while grounding).
    A step budget, not a clock: it grounds in about 880,000 steps, most of them the bottom-up attempt that
    stops at its budget."""
    root = require_corpora() / "ipc2020" / "total-order" / "Minecraft-Regular"
    d = hddl.parse_domain(root / "domain.hddl")
    p = hddl.parse_problem(root / "p-003-003-003-003.hddl")
    lim = Limits(time.monotonic() + 3600)
    g = ground(d, p, limits=lim)
    assert g.stats["method_grounding"] == "top-down"
    assert (len(g.actions), len(g.tasks), len(g.methods)) == (169, 98, 196)
    assert lim.steps < STEP_BUDGET, lim.steps


STEP_BUDGET = 1_200_000
