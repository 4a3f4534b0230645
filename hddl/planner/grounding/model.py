"""The ground model the searches work on: actions as bit masks, tasks, methods, and the
relational structure behind the fact bits; the grounder's errors.

Facts are interned to bit positions; a state is a Python ``int`` used as a bitset.
"""

from __future__ import annotations

from dataclasses import field
from typing import TYPE_CHECKING, Any, Union

from ...source import Span

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ...frozen import dataclass


class GroundError(Exception):
    """The input cannot be grounded (an undeclared name, an unsupported construct).

    ``span`` locates the offending construct when the AST carries one; ``str()`` then starts
    with ``file:line:column``.
    """

    def __init__(self, message: str, span: Span | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.span = span

    def __str__(self) -> str:
        return f"{self.span}: {self.message}" if self.span is not None else self.message


class GroundTimeout(Exception):
    """The deadline passed while grounding."""


# A ground formula that is not a plain conjunction of literals: ("and"|"or", parts) or a literal
# ("lit", bit, positive).  Plain conjunctions are kept as two bit masks instead (the fast path).
#: typed loosely (``tuple[Any, ...]``): a precise recursive union costs more casts than it saves
GF = Union[bool, tuple[Any, ...]]  # noqa: UP007


def eval_formula(f: GF, state: int) -> bool:
    """Evaluate a ground formula tree in ``state``."""
    if f is True or f is False:
        return f
    assert isinstance(f, tuple)
    tag = f[0]
    if tag == "lit":
        bit = f[1]
        assert isinstance(bit, int)
        return bool(state >> bit & 1) is f[2]
    parts = f[1]
    assert isinstance(parts, tuple)
    if tag == "and":
        return all(eval_formula(p, state) for p in parts)
    return any(eval_formula(p, state) for p in parts)


@dataclass(slots=True)
class GroundAction:
    """A ground primitive: preconditions as masks (plus rare formula trees), effects as masks.

    ``hidden`` actions are compiled method preconditions; they never appear in a plan.
    """

    name: str
    args: tuple[str, ...]
    pre_pos: int
    pre_neg: int
    pre_extra: tuple[GF, ...]
    add: int
    delete: int
    #: conditional effects: (pos, neg, extra, add, delete); conditions are read in the old state
    cond: tuple[tuple[int, int, tuple[GF, ...], int, int], ...] = ()
    hidden: bool = False

    @property
    def may_add(self) -> int:
        """Every fact the action may add, those of its conditional effects included (what a
        delete relaxation lets it add)."""
        add = self.add
        for c in self.cond:
            add |= c[3]
        return add

    @property
    def may_delete(self) -> int:
        """Every fact the action may delete, those of its conditional effects included."""
        delete = self.delete
        for c in self.cond:
            delete |= c[4]
        return delete

    def applicable(self, state: int) -> bool:
        if state & self.pre_pos != self.pre_pos or state & self.pre_neg:
            return False
        # most preconditions are plain masks: no generator for the rare formula parts
        return not self.pre_extra or all(eval_formula(f, state) for f in self.pre_extra)

    def apply(self, state: int) -> int:
        """Delete before add; conditional effects evaluated in the state before the action."""
        if not self.cond:
            return (state & ~self.delete) | self.add
        add, delete = self.add, self.delete
        for pos, neg, extra, cadd, cdel in self.cond:
            if (
                state & pos == pos
                and not state & neg
                and all(eval_formula(f, state) for f in extra)
            ):
                add |= cadd
                delete |= cdel
        return (state & ~delete) | add


@dataclass(slots=True)
class GroundTask:
    name: str
    args: tuple[str, ...]
    methods: list[int] = field(default_factory=list)


@dataclass(slots=True)
class GroundMethod:
    """A ground method.  ``subtasks`` are task ids (see :class:`GroundModel`), the hidden
    precondition action first when there is one.  ``preds[i]`` are the indices of the subtasks
    that must come before subtask ``i`` (``None``: totally ordered in list order)."""

    name: str
    task: int
    subtasks: tuple[int, ...]
    preds: tuple[frozenset[int], ...] | None
    args: tuple[str, ...] = ()


@dataclass(slots=True, frozen=True)
class Structure:
    """The relational shape of a ground model, for symmetry detection: what each fact bit
    means, the static facts, and which objects a renaming may exchange.

    Objects are indices into ``objects``.  Two objects share a ``object_class`` exactly when
    they belong to the same types and neither is a domain constant, so a renaming that keeps
    classes (and the static facts) maps the lifted domain onto itself.
    """

    objects: tuple[str, ...]
    object_class: tuple[int, ...]
    #: per fact bit: (predicate key, object indices)
    atoms: tuple[tuple[str, tuple[int, ...]], ...]
    #: the facts of static predicates in the initial state, sorted
    static: tuple[tuple[str, tuple[int, ...]], ...]
    #: object index by lower-case name
    index: dict[str, int]


@dataclass(slots=True)
class GroundModel:
    """The ground problem.  Task ids ``0 .. len(actions)-1`` are primitive (the action of that
    index); ids ``len(actions) + i`` are the compound ``tasks[i]``; the top task is
    ``len(actions)`` (``tasks[0]``), with one method per grounding of the initial network."""

    actions: list[GroundAction]
    tasks: list[GroundTask]
    methods: list[GroundMethod]
    facts: list[str]
    init: int
    goal_pos: int
    goal_neg: int
    goal_extra: tuple[GF, ...]
    #: False when the goal is unsatisfiable by construction (a static goal fact is false)
    goal_possible: bool = True
    total_order: bool = True
    stats: dict[str, float | int | str] = field(default_factory=dict)
    structure: Structure | None = None

    @property
    def top(self) -> int:
        return len(self.actions)

    def is_primitive(self, t: int) -> bool:
        return t < len(self.actions)

    def task_name(self, t: int) -> str:
        n = len(self.actions)
        if t < n:
            a = self.actions[t]
            return f"({' '.join([a.name, *a.args])})"
        g = self.tasks[t - n]
        return f"({' '.join([g.name, *g.args])})"

    def goal_holds(self, state: int) -> bool:
        if state & self.goal_pos != self.goal_pos or state & self.goal_neg:
            return False
        return all(eval_formula(f, state) for f in self.goal_extra)


class GroundMemout(Exception):
    """The memory limit was exceeded while grounding."""


TOP_NAME = "__top"
PREC_PREFIX = "__method_precondition_"
