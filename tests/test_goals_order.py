"""goal_problem's ordering of mapped goal tasks: total by default (dependencies first, then the
goal's order), partial on request."""

from __future__ import annotations

import pytest

import hddl

DOMAIN = """(define (domain bw) (:requirements :typing :hierarchy)
  (:types block) (:predicates (on ?x ?y - block) (on-table ?x - block) (clear ?x - block))
  (:task make-on :parameters (?x ?y - block)) (:task make-on-table :parameters (?x - block))
  (:task make-clear :parameters (?x - block))
  (:method m1 :parameters (?x ?y - block) :task (make-on ?x ?y) :subtasks ())
  (:method m2 :parameters (?x - block) :task (make-on-table ?x) :subtasks ())
  (:method m3 :parameters (?x - block) :task (make-clear ?x) :subtasks ()))"""
TASKS = """(define (tasks t)
  (:task make-on :parameters (?x ?y - block) :precondition () :effect (on ?x ?y))
  (:task make-on-table :parameters (?x - block) :precondition () :effect (on-table ?x))
  (:task make-clear :parameters (?x - block) :precondition () :effect (clear ?x)))"""
PROBLEM = """(define (problem p) (:domain bw) (:objects a b c - block) (:init)
  (:goal (and (clear c) (on c b) (on-table a) (on b a) (clear a))))"""


def _network(order: str) -> hddl.TaskNetwork:
    p = hddl.goal_problem(hddl.parse_domain(DOMAIN), PROBLEM, tasks=hddl.parse_tasks(TASKS), order=order)
    assert p.htn is not None
    return p.htn.network


def test_total_order_puts_supports_first_and_keeps_goal_order_otherwise() -> None:
    n = _network("total")
    assert n.ordered
    assert [repr(s).split(" ", 1)[1] for s in n.subtasks] == [
        "(make-clear c))",
        "(make-on-table a))",
        "(make-clear a))",
        "(make-on b a))",
        "(make-on c b))",
    ]


def test_partial_order_keeps_only_dependencies() -> None:
    n = _network("partial")
    assert not n.ordered and not n.is_total_order
    ids = {s.args[0].name + (s.args[1].name if len(s.args) > 1 else ""): s.id for s in n.subtasks}
    pairs = {(o.before, o.after) for o in n.ordering}
    assert (ids["a"], ids["ba"]) in pairs  # (on-table a) before (on b a)
    assert (ids["ba"], ids["cb"]) in pairs  # towers bottom-up


def test_unknown_order_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="order must be"):
        _network("sideways")
