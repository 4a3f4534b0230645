"""Method splitting (``hddl.planner.grounding.split``): a method's local choice grounded as a
task of its own, so instances add up instead of multiplying.  Verdicts are counts (ground
methods, expansions), never clocks."""

from __future__ import annotations

import pytest

import hddl
from hddl.planner.augment import ground_with_all_actions
from hddl.planner.grounding import GroundModel, ground, is_part
from hddl.planner.grounding.split import split_method
from hddl.planner.limits import Limits
from tests.conftest import require_corpora

# Childsnack's pattern, small: serving a child picks a sandwich, a tray and (only to make the
# sandwich, the first subtask) a bread and a filling.
SNACK = """
(define (domain snack) (:requirements :typing :hierarchy :method-preconditions
    :negative-preconditions)
  (:types child bread filling sandwich tray)
  (:predicates (hungry ?c - child) (fed ?c - child) (fresh ?b - bread) (full ?f - filling)
    (made ?s - sandwich) (unused ?s - sandwich) (on ?s - sandwich ?t - tray) (stale ?b - bread))
  (:task serve :parameters (?c - child))
  (:method m-serve
    :parameters (?c - child ?s - sandwich ?b - bread ?f - filling ?t - tray)
    :task (serve ?c)
    :precondition (and (hungry ?c) (unused ?s) (not (stale ?b)))
    :ordered-subtasks (and (make ?s ?b ?f) (put ?s ?t) (give ?s ?t ?c)))
  (:action make :parameters (?s - sandwich ?b - bread ?f - filling)
    :precondition (and (fresh ?b) (full ?f) (unused ?s))
    :effect (and (made ?s) (not (unused ?s)) (not (fresh ?b)) (not (full ?f))))
  (:action put :parameters (?s - sandwich ?t - tray) :precondition (made ?s)
    :effect (on ?s ?t))
  (:action give :parameters (?s - sandwich ?t - tray ?c - child) :precondition (on ?s ?t)
    :effect (and (fed ?c) (not (hungry ?c)) (not (on ?s ?t)))))
"""


def _snack_problem(n: int, trays: int = 2, extra: str = "(stale b0)") -> hddl.ast.Problem:
    """``n`` children, sandwiches and fillings, ``n + 1`` breads (by default the first one
    stale), ``trays`` trays."""
    objs = " ".join(
        " ".join(f"{p}{i}" for i in range(k)) + f" - {t}"
        for p, t, k in (("c", "child", n), ("s", "sandwich", n), ("b", "bread", n + 1),
                        ("f", "filling", n), ("t", "tray", trays))
    )
    init = " ".join(f"(hungry c{i}) (unused s{i}) (full f{i})" for i in range(n))
    init += " " + " ".join(f"(fresh b{i})" for i in range(n + 1))
    htn = " ".join(f"(serve c{i})" for i in range(n))
    return hddl.parse_problem(
        f"(define (problem q) (:domain snack) (:objects {objs})"
        f" (:htn :ordered-subtasks (and {htn})) (:init {init} {extra}))"
    )


def _domain_methods(g: GroundModel) -> int:
    return sum(1 for m in g.methods if m.task != g.top)


def test_a_local_choice_is_grounded_apart_and_instances_add_up() -> None:
    """8 children, sandwiches and fillings, 8 good breads: unsplit, m-serve has 8 children x 8
    sandwiches x 8 breads x 8 fillings x 2 trays = 8,192 instances; split, 8 x 8 x 2 = 128
    outer methods and 8 x 8 x 8 = 512 part methods (one part task per sandwich)."""
    d, p = hddl.parse_domain(SNACK), _snack_problem(8)
    whole = ground(d, p, split=False)
    parts = ground(d, p)
    assert _domain_methods(whole) == 8 * 8 * 8 * 8 * 2
    assert parts.stats["split_methods"] == 1
    assert _domain_methods(parts) == 8 * 8 * 2 + 8 * 8 * 8
    assert sum(1 for t in parts.tasks if is_part(t.name)) == 8
    assert not any(is_part(t.name) for t in whole.tasks)


def test_a_split_model_plans_like_the_unsplit_one_and_plans_show_no_part_task() -> None:
    d, p = hddl.parse_domain(SNACK), _snack_problem(4)
    r = hddl.plan(d, p, max_nodes=10_000)
    assert r.status is hddl.PlanStatus.SOLVED and r.plan is not None
    assert r.stats.extra["split_methods"] == 1
    assert [s.name for s in r.plan.steps] == ["make", "put", "give"] * 4
    # the stale bread is never used: its precondition moved into the part method
    assert all(s.args[1] != "b0" for s in r.plan.steps if s.name == "make")
    assert not any(is_part(dec.task) for dec in r.plan.decompositions)
    # each m-serve decomposition lists its three subtasks, the part task spliced out
    assert [len(dec.children) for dec in r.plan.decompositions] == [3] * 4
    assert hddl.verify(d, p, r.plan).ok


def test_a_choice_the_state_determines_grounds_to_the_unsplit_model() -> None:
    """With one bread and one filling per sandwich and a single tray, each part task instance
    has one method: the grounder joins the parts back and ends with the model (numbering
    included) that it builds without splitting."""
    dom = SNACK.replace(
        ":precondition (and (fresh ?b) (full ?f) (unused ?s))",
        ":precondition (and (fresh ?b) (full ?f) (unused ?s) (pair ?s ?b ?f))",
    ).replace("(stale ?b - bread))", "(stale ?b - bread) (pair ?s - sandwich ?b - bread ?f - filling))")
    d = hddl.parse_domain(dom)
    p = _snack_problem(3, trays=1, extra="(pair s0 b1 f0) (pair s1 b1 f1) (pair s2 b2 f2)")
    a, b = ground(d, p), ground(d, p, split=False)
    assert a.stats["split_methods"] == 0
    shape = [
        [(m.name, m.task, m.subtasks) for m in g.methods] + [(t.name, t.args) for t in g.tasks]
        for g in (a, b)
    ]
    assert shape[0] == shape[1]
    assert [(x.name, x.args) for x in a.actions] == [(x.name, x.args) for x in b.actions]


def test_no_split_in_partial_order_models_or_with_task_insertion() -> None:
    """Between a method's precondition and its first subtask, a partial order or an inserted
    action may run other actions: a split method would check the rest of its precondition in
    another state."""
    po = SNACK.replace(":ordered-subtasks (and (make ?s ?b ?f) (put ?s ?t) (give ?s ?t ?c))",
                       ":subtasks (and (make ?s ?b ?f) (put ?s ?t) (give ?s ?t ?c))")
    g = ground(hddl.parse_domain(po), _snack_problem(3))
    assert g.stats["split_methods"] == 0
    assert not any(is_part(t.name) for t in g.tasks)
    ins = ground_with_all_actions(hddl.parse_domain(SNACK), _snack_problem(3))
    assert not any(is_part(t.name) for t in ins.model.tasks)


def _method(text: str) -> hddl.ast.Method:
    d = hddl.parse_domain(
        "(define (domain x) (:predicates (p ?a) (q ?a ?b)) (:task t :parameters (?a))"
        f" {text} (:action a :parameters (?a ?b)) (:action b :parameters (?a)))"
    )
    return d.methods[0]


@pytest.mark.parametrize(
    ("text", "outer", "part"),
    [
        # ?y only in the precondition and the first subtask: the choice
        ("(:method m :parameters (?x ?y) :task (t ?x) :precondition (q ?x ?y)"
         " :ordered-subtasks (and (a ?x ?y) (b ?x)))", ["?x"], ["?x", "?y"]),
        # ?y only in the precondition: a part with no subtask, first in the outer network
        ("(:method m :parameters (?x ?y) :task (t ?x) :precondition (and (p ?x) (q ?y ?y))"
         " :ordered-subtasks (b ?x))", ["?x"], ["?y"]),
        # ?y also in a later subtask: no choice
        ("(:method m :parameters (?x ?y) :task (t ?x) :precondition (q ?x ?y)"
         " :ordered-subtasks (and (a ?x ?y) (b ?y)))", None, None),
        # ?y in the head: ?x is the choice
        ("(:method m :parameters (?x ?y) :task (t ?y) :precondition (q ?x ?y)"
         " :ordered-subtasks (a ?x ?y))", ["?y"], ["?x", "?y"]),
        # every variable in the head: no choice
        ("(:method m :parameters (?x) :task (t ?x) :precondition (p ?x)"
         " :ordered-subtasks (b ?x))", None, None),
        # ?y in a constraint: no choice
        ("(:method m :parameters (?x ?y) :task (t ?x)"
         " :ordered-subtasks (a ?x ?y) :constraints (not (= ?x ?y)))", None, None),
    ],
)
def test_what_counts_as_a_local_choice(text: str, outer: list[str] | None,
                                       part: list[str] | None) -> None:
    sp = split_method(_method(text), 0)
    if outer is None:
        assert sp is None
        return
    assert sp is not None
    assert [p.name for p in sp.outer.parameters] == outer
    assert [p.name for p in sp.part.parameters] == part
    assert sp.outer.subtasks[0].task == sp.task.name == sp.part.task
    assert len(sp.outer.subtasks) == len(sp.whole.subtasks) + (0 if sp.part.subtasks else 1)


def _ipc(domain: str, problem: str) -> tuple[hddl.ast.Domain, hddl.ast.Problem]:
    root = require_corpora() / "ipc2020" / "total-order" / domain
    return hddl.parse_domain(root / "domain.hddl"), hddl.parse_problem(root / problem)


def test_childsnack_grounds_a_tenth_of_the_methods() -> None:
    """IPC 2020 Childsnack p01: 10,920 ground methods unsplit (0.5-1 s of the planner's time
    went to grounding them), 1,066 split; planned and verified within a node budget."""
    d, p = _ipc("Childsnack", "p01.hddl")
    r = hddl.plan(d, p, max_nodes=1_000)
    assert r.status is hddl.PlanStatus.SOLVED and r.plan is not None
    assert r.stats.ground_methods <= 1_100, r.stats.ground_methods
    assert hddl.verify(d, p, r.plan).ok


def test_minecraft_player_grounds_a_tenth_of_the_methods() -> None:
    """IPC 2020 Minecraft-Player p-003-003-003-003: unsplit, ``find-way-change-dir`` and
    ``find-way-stop`` have one instance per position of the player (a choice only their first
    subtask ``walk`` uses) for every ``findway`` instance: 177,088 methods after pruning
    (280,648 raw, 2.6 million grounding steps; on the larger problems more than 2,000,000 raw
    methods, the grounder's bound).  Split: 15,680 after pruning."""
    d, p = _ipc("Minecraft-Player", "p-003-003-003-003.hddl")
    lim = Limits()
    g = ground(d, p, limits=lim)
    assert int(g.stats["split_methods"]) > 0
    assert len(g.methods) < 20_000, len(g.methods)
    assert int(g.stats["raw_methods"]) < 40_000, g.stats["raw_methods"]
    assert lim.steps < 1_600_000, lim.steps


def test_planning_a_split_model_leaves_no_cyclic_garbage() -> None:
    """plan() pauses the cyclic collector; splicing the part tasks out of the plan must not
    build reference cycles."""
    import gc

    d, p = hddl.parse_domain(SNACK), _snack_problem(3)
    gc.collect()
    was = gc.isenabled()
    gc.disable()
    try:
        r = hddl.plan(d, p, max_nodes=10_000)
        assert r.status is hddl.PlanStatus.SOLVED
        assert gc.collect() == 0
    finally:
        if was:
            gc.enable()


def test_a_split_that_does_not_halve_the_methods_is_ground_unsplit() -> None:
    """Two of everything, one tray: 16 methods unsplit, 4 + 8 split.  Not worth another method
    order (the searches break ties by it): the grounder keeps the unsplit model."""
    d, p = hddl.parse_domain(SNACK), _snack_problem(2, trays=1)
    a, b = ground(d, p), ground(d, p, split=False)
    assert a.stats["split_methods"] == 0 and _domain_methods(b) == 16
    assert [(m.name, m.task, m.subtasks) for m in a.methods] == [
        (m.name, m.task, m.subtasks) for m in b.methods
    ]
