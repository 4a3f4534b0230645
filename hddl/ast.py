"""The HDDL abstract syntax tree.

Nodes are frozen, slotted dataclasses.  Sequences are tuples in source order.  Every node keeps
its source :class:`~hddl.source.Span` and attached ``;`` comments, both excluded from equality and
hashing, so ``parse(dumps(parse(x))) == parse(x)`` holds.

Names keep the spelling of the source (the writer prints them as written; PANDA compares names
case-sensitively).  HDDL itself is case-insensitive: lookups (``domain.task("Move")``) and the
validator compare case-folded names, see :func:`key`.

Variables are :class:`Var` with the leading ``?`` kept in ``name``; objects and constants are
:class:`Const`.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (p ?x))
...   (:task t :parameters (?x)) (:method m :parameters (?x) :task (t ?x) :subtasks ())
...   (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))''')
>>> [m.name for m in d.methods_for("T")]
['m']
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import field
from typing import TYPE_CHECKING, Any

from .frozen import finish as _finish_classes
from .source import Span

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, made without compiling six functions per class (see hddl.frozen)
    from .frozen import dataclass

__all__ = [
    "Action",
    "And",
    "Atom",
    "CausalLink",
    "Comparison",
    "Const",
    "Decomposition",
    "Domain",
    "Effect",
    "Either",
    "Equals",
    "Exists",
    "Forall",
    "Formula",
    "FunctionDecl",
    "FunctionTerm",
    "Imply",
    "Increase",
    "InitialNetwork",
    "Method",
    "Metric",
    "Node",
    "Not",
    "Number",
    "NumericAssign",
    "NumericExpr",
    "Or",
    "Ordering",
    "Parameter",
    "Plan",
    "PlanStep",
    "Predicate",
    "Problem",
    "Subtask",
    "Task",
    "TaskAnnotations",
    "TaskNetwork",
    "Term",
    "TypeDecl",
    "TypeRef",
    "Var",
    "When",
    "key",
]


def key(name: str) -> str:
    """The comparison key of a name: HDDL names and keywords are case-insensitive."""
    return name.casefold()


def _span() -> Any:
    return field(default=None, compare=False, hash=False, repr=False)


def _comments() -> Any:
    return field(default=(), compare=False, hash=False, repr=False)


# --------------------------------------------------------------------------------------------
# terms and types


@dataclass(frozen=True, slots=True)
class Var:
    """A variable, ``name`` with its leading ``?``."""

    name: str
    span: Span | None = _span()

    def __repr__(self) -> str:
        return self.name

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, slots=True)
class Const:
    """An object or constant name."""

    name: str
    span: Span | None = _span()

    def __repr__(self) -> str:
        return self.name

    def __str__(self) -> str:
        return self.name


Term = Var | Const


@dataclass(frozen=True, slots=True)
class Either:
    """``(either t1 t2 ...)``."""

    types: tuple[str, ...]
    span: Span | None = _span()

    def __repr__(self) -> str:
        return f"(either {' '.join(self.types)})"


#: a type in a typed list: a name, ``(either ...)``, or ``None`` when untyped (means ``object``)
TypeRef = str | Either | None


def type_names(t: TypeRef) -> tuple[str, ...]:
    """The type names a :data:`TypeRef` admits (``("object",)`` when untyped)."""
    if t is None:
        return ("object",)
    if isinstance(t, Either):
        return t.types
    return (t,)


@dataclass(frozen=True, slots=True)
class Parameter:
    """A typed name: a parameter ``?x - block``, an object or a constant ``a - block``."""

    name: str
    type: TypeRef = None
    span: Span | None = _span()

    def __repr__(self) -> str:
        return self.name if self.type is None else f"{self.name} - {self.type!r}".replace("'", "")


@dataclass(frozen=True, slots=True)
class TypeDecl:
    """``name - parent`` in ``:types`` (parent ``None``: a direct subtype of ``object``)."""

    name: str
    parent: TypeRef = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()


# --------------------------------------------------------------------------------------------
# numeric expressions


@dataclass(frozen=True, slots=True)
class Number:
    """A numeric constant ``3``, ``0.5``."""

    value: float | int
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class FunctionTerm:
    """``(total-cost)``, ``(f ?x)``."""

    name: str
    args: tuple[Term, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class BinaryOp:
    """``(+ a b)``, ``(- a b)``, ``(* a b)``, ``(/ a b)``."""

    op: str
    left: NumericExpr
    right: NumericExpr
    span: Span | None = _span()


NumericExpr = Number | FunctionTerm | BinaryOp


# --------------------------------------------------------------------------------------------
# formulas and effects


@dataclass(frozen=True, slots=True)
class Atom:
    """An atom ``(predicate args...)``."""

    predicate: str
    args: tuple[Term, ...] = ()
    span: Span | None = _span()

    def __repr__(self) -> str:
        return f"({' '.join([self.predicate, *map(str, self.args)])})"


@dataclass(frozen=True, slots=True)
class Equals:
    """``(= t1 t2)`` between terms."""

    left: Term
    right: Term
    span: Span | None = _span()

    def __repr__(self) -> str:
        return f"(= {self.left} {self.right})"


@dataclass(frozen=True, slots=True)
class Comparison:
    """A numeric comparison ``(< e1 e2)`` etc. (``op`` one of ``< <= > >= =``)."""

    op: str
    left: NumericExpr
    right: NumericExpr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Not:
    """A negation ``(not formula)``."""

    arg: Formula
    span: Span | None = _span()

    def __repr__(self) -> str:
        return f"(not {self.arg!r})"


@dataclass(frozen=True, slots=True)
class And:
    """A conjunction; ``And(())`` is ``(and)`` or ``()``, the empty (true) formula."""

    args: tuple[Formula, ...] = ()
    span: Span | None = _span()

    def __repr__(self) -> str:
        return f"(and {' '.join(map(repr, self.args))})" if self.args else "(and)"


@dataclass(frozen=True, slots=True)
class Or:
    """A disjunction ``(or ...)``."""

    args: tuple[Formula, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Imply:
    """An implication ``(imply antecedent consequent)``."""

    antecedent: Formula
    consequent: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Exists:
    """Existential quantification ``(exists (?x - t) body)``."""

    parameters: tuple[Parameter, ...]
    body: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Forall:
    """Universal quantification, in formulas and in effects (then ``body`` is an effect)."""

    parameters: tuple[Parameter, ...]
    body: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class When:
    """A conditional effect ``(when condition effect)``."""

    condition: Formula
    effect: Formula
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Increase:
    """``(increase (total-cost) 1)``; ``op`` also ``decrease``, ``assign``, ``scale-up``, ``scale-down``."""

    fluent: FunctionTerm
    amount: NumericExpr
    op: str = "increase"
    span: Span | None = _span()


#: preconditions, goals, constraints and effects share one union; effects use the subset
#: Atom, Not(Atom), And, Forall, When, Increase.
Formula = Atom | Equals | Comparison | Not | And | Or | Imply | Exists | Forall | When | Increase
Effect = Formula


def conjuncts(f: Formula | None) -> tuple[Formula, ...]:
    """The top-level conjuncts of a formula (``()`` for ``None`` and the empty conjunction)."""
    if f is None:
        return ()
    if isinstance(f, And):
        out: list[Formula] = []
        for a in f.args:
            out.extend(conjuncts(a))
        return tuple(out)
    return (f,)


# --------------------------------------------------------------------------------------------
# declarations


@dataclass(frozen=True, slots=True)
class Predicate:
    """A predicate declaration ``(p ?x - t)`` of ``:predicates``."""

    name: str
    parameters: tuple[Parameter, ...] = ()
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()

    @property
    def arity(self) -> int:
        return len(self.parameters)


@dataclass(frozen=True, slots=True)
class FunctionDecl:
    """A numeric function ``(total-cost) - number``."""

    name: str
    parameters: tuple[Parameter, ...] = ()
    type: str | None = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()


@dataclass(frozen=True, slots=True)
class Task:
    """A compound task, or an annotated task (with ``precondition``/``effect``)."""

    name: str
    parameters: tuple[Parameter, ...] = ()
    precondition: Formula | None = None
    effect: Formula | None = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()

    @property
    def arity(self) -> int:
        return len(self.parameters)

    @property
    def is_marked_root(self) -> bool:
        """True when the name contains ``root`` or a comment says ``ROOT TASK``."""
        return "root" in key(self.name) or any("root task" in key(c) for c in self.comments)


@dataclass(frozen=True, slots=True)
class Subtask:
    """One entry of a task network: ``(id (task args...))`` or ``(task args...)`` (no id)."""

    task: str
    args: tuple[Term, ...] = ()
    id: str | None = None
    span: Span | None = _span()

    def __repr__(self) -> str:
        inner = f"({' '.join([self.task, *map(str, self.args)])})"
        return f"({self.id} {inner})" if self.id else inner


@dataclass(frozen=True, slots=True)
class Ordering:
    """``(< before after)`` between subtask ids."""

    before: str
    after: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class CausalLink:
    """``(producer literal consumer)`` of a hybrid-HDDL ``:causallinks`` list (subtask ids)."""

    producer: str
    literal: Formula
    consumer: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class TaskNetwork:
    """Subtasks, orderings and constraints of a method or the problem's ``:htn``.

    ``ordered`` is True for ``:ordered-subtasks``/``:ordered-tasks`` (a total order in source
    order); otherwise ``ordering`` lists the ``<`` constraints of ``:subtasks``/``:tasks``.
    """

    subtasks: tuple[Subtask, ...] = ()
    ordering: tuple[Ordering, ...] = ()
    constraints: Formula | None = None
    ordered: bool = False
    span: Span | None = _span()
    #: ``:causallinks`` of hybrid HDDL (a few IPC 2020 "other" domains), in source order
    causal_links: tuple[CausalLink, ...] = ()

    @property
    def is_total_order(self) -> bool:
        """True when the subtasks are totally ordered (declared so, or by ``:ordering``)."""
        n = len(self.subtasks)
        if self.ordered or n <= 1:
            return True
        ids = [s.id for s in self.subtasks]
        if any(i is None for i in ids):
            return False
        # totally ordered iff peeling the ordering graph leaves exactly one task without a
        # predecessor at every step (a cycle leaves none: not an order at all)
        preds: dict[str, set[str]] = {key(i): set() for i in ids if i is not None}
        for o in self.ordering:
            before, after = key(o.before), key(o.after)
            if before in preds and after in preds and before != after:
                preds[after].add(before)
        while preds:
            sources = [k for k, p in preds.items() if not p]
            if len(sources) != 1:
                return False
            del preds[sources[0]]
            for p in preds.values():
                p.discard(sources[0])
        return True

    def subtask(self, id: str) -> Subtask | None:
        k = key(id)
        return next((s for s in self.subtasks if s.id is not None and key(s.id) == k), None)


@dataclass(frozen=True, slots=True)
class Method:
    """A method: the compound task it decomposes (``task`` with ``task_args``), its parameters,
    precondition and task network."""

    name: str
    parameters: tuple[Parameter, ...]
    task: str
    task_args: tuple[Term, ...]
    network: TaskNetwork = TaskNetwork()
    precondition: Formula | None = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()
    #: span of the ``:task (...)`` head, for diagnostics
    task_span: Span | None = _span()

    @property
    def subtasks(self) -> tuple[Subtask, ...]:
        return self.network.subtasks

    def __repr__(self) -> str:
        head = " ".join([self.task, *map(str, self.task_args)])
        return f"Method({self.name}: ({head}) -> {list(self.network.subtasks)})"


@dataclass(frozen=True, slots=True)
class Action:
    """A primitive action: parameters, precondition and effect."""

    name: str
    parameters: tuple[Parameter, ...] = ()
    precondition: Formula | None = None
    effect: Formula | None = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()

    @property
    def arity(self) -> int:
        return len(self.parameters)


def _find(items: tuple[Any, ...], name: str) -> Any:
    k = key(name)
    return next((x for x in items if key(x.name) == k), None)


@dataclass(frozen=True, slots=True)
class Domain:
    """An HDDL (or plain PDDL) domain.

    >>> Domain("d").task("missing") is None
    True
    """

    name: str
    requirements: tuple[str, ...] = ()
    types: tuple[TypeDecl, ...] = ()
    constants: tuple[Parameter, ...] = ()
    predicates: tuple[Predicate, ...] = ()
    functions: tuple[FunctionDecl, ...] = ()
    tasks: tuple[Task, ...] = ()
    methods: tuple[Method, ...] = ()
    actions: tuple[Action, ...] = ()
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()
    #: comments after the last declaration, before the closing parenthesis
    trailing_comments: tuple[str, ...] = _comments()

    def task(self, name: str) -> Task | None:
        return _find(self.tasks, name)  # type: ignore[no-any-return]

    def action(self, name: str) -> Action | None:
        return _find(self.actions, name)  # type: ignore[no-any-return]

    def method(self, name: str) -> Method | None:
        return _find(self.methods, name)  # type: ignore[no-any-return]

    def predicate(self, name: str) -> Predicate | None:
        return _find(self.predicates, name)  # type: ignore[no-any-return]

    def methods_for(self, task: str | Task) -> list[Method]:
        """The methods whose head is ``task`` (case-insensitive), in source order."""
        k = key(task.name if isinstance(task, Task) else task)
        return [m for m in self.methods if key(m.task) == k]

    @property
    def is_hierarchical(self) -> bool:
        return bool(self.tasks or self.methods)

    def __repr__(self) -> str:
        return (
            f"Domain({self.name}: {len(self.types)} types, {len(self.predicates)} predicates, "
            f"{len(self.tasks)} tasks, {len(self.methods)} methods, {len(self.actions)} actions)"
        )


@dataclass(frozen=True, slots=True)
class InitialNetwork:
    """The problem's ``:htn``: optional parameters and a task network."""

    parameters: tuple[Parameter, ...] = ()
    network: TaskNetwork = TaskNetwork()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class NumericAssign:
    """``(= (total-cost) 0)`` in ``:init``."""

    fluent: FunctionTerm
    value: NumericExpr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Metric:
    """``(:metric minimize (total-cost))``."""

    direction: str
    expression: NumericExpr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Problem:
    """An HDDL problem, or a plain PDDL problem (``htn`` is ``None``)."""

    name: str
    domain: str
    requirements: tuple[str, ...] = ()
    objects: tuple[Parameter, ...] = ()
    htn: InitialNetwork | None = None
    init: tuple[Atom | NumericAssign, ...] = ()
    goal: Formula | None = None
    metric: Metric | None = None
    constraints: Formula | None = None
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()
    trailing_comments: tuple[str, ...] = _comments()

    def object(self, name: str) -> Parameter | None:
        return _find(self.objects, name)  # type: ignore[no-any-return]

    def __repr__(self) -> str:
        return (
            f"Problem({self.name} for {self.domain}: {len(self.objects)} objects, "
            f"{len(self.init)} init facts)"
        )


@dataclass(frozen=True, slots=True)
class TaskAnnotations:
    """An HTN-Maker annotated-tasks file ``(define (tasks NAME) (:task ...) ...)``."""

    name: str
    tasks: tuple[Task, ...] = ()
    span: Span | None = _span()
    comments: tuple[str, ...] = _comments()
    #: comments after the last task, before the closing parenthesis
    trailing_comments: tuple[str, ...] = _comments()

    def task(self, name: str) -> Task | None:
        return _find(self.tasks, name)  # type: ignore[no-any-return]

    def __iter__(self) -> Iterator[Task]:
        return iter(self.tasks)


# --------------------------------------------------------------------------------------------
# plans (IPC 2020 format)


@dataclass(frozen=True, slots=True)
class PlanStep:
    """A primitive line ``id name args``."""

    id: int
    name: str
    args: tuple[str, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Decomposition:
    """A decomposition line ``id task args -> method children``."""

    id: int
    task: str
    args: tuple[str, ...]
    method: str
    children: tuple[int, ...] = ()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Plan:
    """A plan in the IPC 2020 format: primitive steps in execution order, root ids and the
    decomposition (empty for a plain sequence of actions)."""

    steps: tuple[PlanStep, ...] = ()
    roots: tuple[int, ...] = ()
    decompositions: tuple[Decomposition, ...] = ()
    span: Span | None = _span()

    @property
    def actions(self) -> list[tuple[str, tuple[str, ...]]]:
        return [(s.name, s.args) for s in self.steps]

    def __len__(self) -> int:
        return len(self.steps)


Node = Domain | Problem | TaskAnnotations | Plan


# --------------------------------------------------------------------------------------------
# notebook rendering: Jupyter asks for these; hddl.view (and networkx) load only then.  Attached
# here rather than in the class bodies so the nodes' fields, equality and text reprs stay as
# they are.


def _repr_view(kind: str) -> Any:
    def method(self: Any) -> str:
        from . import view

        return getattr(view, f"{type(self).__name__.lower()}_repr_{kind}")(self)  # type: ignore[no-any-return]

    method.__name__ = f"_repr_{kind}_"
    method.__doc__ = f"The notebook view ({kind}), small; hddl.view draws the whole."
    return method


for _cls in (Domain, Plan):
    # setattr: the classes declare no such attribute, for the type checker either
    setattr(_cls, "_repr_html_", _repr_view("html"))  # noqa: B010
    setattr(_cls, "_repr_svg_", _repr_view("svg"))  # noqa: B010
del _cls


# the generated methods of this module's classes, in one compilation (see hddl.frozen)
_finish_classes()
