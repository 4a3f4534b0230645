"""A small STRIPS state applier for renderers: a plan's states from the problem's ``:init``.

Renderers draw states, so they need the state after every action.  This module applies a
plan's PDDL actions in order on a problem's objects: arguments are checked against the action's
parameters, preconditions against the state (a plan that does not apply is reported with the
step, the action and the first false condition).  The semantics of formulas and effects --
delete before add, conditional and universal effects, quantifiers over the objects -- are the
toolkit's own (:class:`hddl.verification.world.World`, which ``hddl.verify`` uses); numeric
fluents are not drawn.

States are frozensets of :data:`GroundAtom` tuples of case-folded names; :meth:`World.spell`
prints an atom with the domain's predicate and the problem's object spelling, e.g.
``"(on-table A)"``.

>>> import hddl
>>> from vision2htn.render.state import World
>>> d = hddl.Domain("d", predicates=(hddl.Predicate("p", (hddl.Parameter("?x"),)),),
...     actions=(hddl.Action("a", (hddl.Parameter("?x"),), None,
...         hddl.Atom("p", (hddl.Var("?x"),))),))
>>> pr = hddl.Problem("q", "d", objects=(hddl.Parameter("o1"),))
>>> w = World(d, pr)
>>> s = w.apply(w.initial_state(), "a", ["O1"], step=0)
>>> [w.spell(x) for x in sorted(s)]
['(p o1)']
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from hddl import Action, Domain, Problem
from hddl.ast import Formula, TypeRef, type_names
from hddl.verification.world import State as _Facts
from hddl.verification.world import Unbound
from hddl.verification.world import World as _Semantics

__all__ = ["GroundAtom", "RenderError", "State", "Step", "World", "simulate"]

#: a ground atom: (predicate key, argument keys...), all case-folded
GroundAtom = tuple[str, ...]
State = frozenset[GroundAtom]


class RenderError(ValueError):
    """A plan, domain or problem that cannot be rendered; the message says which step and why."""


def _key(name: str) -> str:
    return name.casefold()


@dataclass(frozen=True)
class Step:
    """One applied action: its position, the action (domain spelling), arguments (problem
    spelling) and the state after it."""

    index: int
    action: str
    args: tuple[str, ...]
    state: State


class World:
    """Objects, types and actions of one domain/problem pair."""

    def __init__(self, domain: Domain, problem: Problem) -> None:
        self.domain = domain
        self.problem = problem
        self._sem = _Semantics(domain, problem)
        #: object key -> (spelling, declared type)
        self.objects: dict[str, tuple[str, str]] = {}
        for p in (*domain.constants, *problem.objects):
            self.objects.setdefault(_key(p.name), (p.name, type_names(p.type)[0]))
        self._pred_spelling = {_key(p.name): p.name for p in domain.predicates}
        self._actions = {_key(a.name): a for a in domain.actions}

    # ---------------------------------------------------------------------------------------
    # naming

    def obj(self, name: str) -> str:
        """The problem's spelling of object ``name`` (any case)."""
        return self._sem.spelling(name)

    def type_of(self, name: str) -> str:
        entry = self.objects.get(_key(name))
        return entry[1] if entry else "object"

    def spell(self, atom: GroundAtom) -> str:
        """``("on", "a", "b")`` as ``"(on A B)"`` in the source spelling."""
        pred = self._pred_spelling.get(atom[0], atom[0])
        return "(" + " ".join([pred, *(self.obj(a) for a in atom[1:])]) + ")"

    def spell_state(self, state: Iterable[GroundAtom]) -> list[str]:
        """The state's atoms spelled, sorted (by the spelled text)."""
        return sorted(self.spell(a) for a in state)

    def is_subtype(self, t: str, ancestor: str) -> bool:
        """True when type ``t`` is ``ancestor`` or below it (everything is an ``object``)."""
        return _key(ancestor) in self._sem.ancestors(t)

    def objects_of(self, type_ref: TypeRef) -> list[str]:
        """Object keys of a parameter's type, in declaration order."""
        return list(self._sem.objects_of(type_ref))

    # ---------------------------------------------------------------------------------------
    # states

    def initial_state(self) -> State:
        return self._sem.initial_state().facts

    def action(self, name: str) -> Action:
        a = self._actions.get(_key(name))
        if a is None:
            known = ", ".join(x.name for x in self.domain.actions) or "none"
            raise RenderError(f"unknown action {name!r} (the domain's actions: {known})")
        return a

    def apply(self, state: State, name: str, args: Sequence[str], *, step: int) -> State:
        """The state after action ``name(args)``; :class:`RenderError` when it does not apply."""
        action = self.action(name)
        where = f"step {step} ({' '.join([action.name, *args])})"
        if len(args) != len(action.parameters):
            raise RenderError(
                f"{where}: {action.name} takes {len(action.parameters)} arguments, "
                f"got {len(args)}"
            )
        binding: dict[str, str] = {}
        for param, arg in zip(action.parameters, args, strict=True):
            k = _key(arg)
            if k not in self.objects:
                raise RenderError(f"{where}: unknown object {arg!r}")
            if not self._sem.has_type(k, param.type):
                raise RenderError(
                    f"{where}: {arg} is a {self.objects[k][1]}, but {param.name} must be "
                    f"{' or '.join(type_names(param.type))}"
                )
            binding[_key(param.name)] = k
        facts = _Facts(state)
        try:
            false = self._sem.failing_parts(action.precondition, facts, binding)
            if false:
                raise RenderError(f"{where}: precondition not satisfied: {false[0]} is false")
            return self._sem.apply(action.effect, facts, binding).facts
        except Unbound as exc:
            raise RenderError(f"{where}: free variable {exc.var} in {action.name}") from None

    def holds(self, f: Formula | None, state: State, binding: Mapping[str, str]) -> bool:
        """Whether formula ``f`` is true in ``state`` under ``binding`` (variable key -> object)."""
        return self._sem.holds(f, _Facts(state), binding)


def simulate(world: World, plan: Sequence[tuple[str, Sequence[str]]]) -> list[Step]:
    """Apply ``plan`` from the initial state: one :class:`Step` per action (spelled names)."""
    state = world.initial_state()
    steps: list[Step] = []
    for i, (name, args) in enumerate(plan):
        state = world.apply(state, name, args, step=i)
        steps.append(
            Step(i, world.action(name).name, tuple(world.obj(a) for a in args), state)
        )
    return steps
