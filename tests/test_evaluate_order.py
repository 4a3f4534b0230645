"""evaluate(): a problem the totally ordered goal network cannot solve is retried with only the
goals' dependencies ordered."""

from __future__ import annotations

from pathlib import Path

from budgets import BUDGET

import hddl
import vision2htn
from vision2htn.evaluation import ProblemStatus

DOMAIN = """(define (domain lock) (:requirements :hierarchy :negative-preconditions)
  (:predicates (g1) (g2) (locked))
  (:task t1 :parameters ()) (:task t2 :parameters ())
  (:method m1 :parameters () :task (t1) :ordered-subtasks (and (do1)))
  (:method m2 :parameters () :task (t2) :ordered-subtasks (and (do2)))
  ; doing the first goal locks the second one out: only the other order works
  (:action do1 :parameters () :precondition (not (g1)) :effect (and (g1) (locked)))
  (:action do2 :parameters () :precondition (not (locked)) :effect (g2)))"""
TASKS = """(define (tasks lock-tasks)
  (:task t1 :parameters () :precondition () :effect (g1))
  (:task t2 :parameters () :precondition () :effect (g2)))"""
PROBLEM = """(define (problem p) (:domain lock) (:init) (:goal (and (g1) (g2))))"""


def test_total_order_unsolvable_is_retried_partially(tmp_path: Path) -> None:
    (tmp_path / "d.hddl").write_text(DOMAIN)
    (tmp_path / "t.pddl").write_text(TASKS)
    (tmp_path / "basic").mkdir()
    (tmp_path / "basic" / "p.pddl").write_text(PROBLEM)
    # the premise: in the goal's order the problem has no plan
    total = hddl.goal_problem(hddl.parse_domain(DOMAIN), PROBLEM, tasks=hddl.parse_tasks(TASKS))
    assert hddl.plan(hddl.parse_domain(DOMAIN), total, timeout=None, max_nodes=BUDGET).status is hddl.PlanStatus.UNSOLVABLE
    ev = vision2htn.evaluate(tmp_path / "d.hddl", {"basic": [tmp_path / "basic" / "p.pddl"]},
                             tasks=tmp_path / "t.pddl", jobs=1, timeout=None, max_nodes=BUDGET)
    (result,) = ev.results
    assert result.status is ProblemStatus.SOLVED, result.message
    assert "totally ordered" in result.message
    assert result.plan_length == 2
