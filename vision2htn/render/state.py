"""A small STRIPS state applier for renderers: a plan's states from the problem's ``:init``.

Renderers draw states, so they need the state after every action.  This module grounds the
PDDL actions of a domain on a problem's objects and applies them in order: preconditions are
checked (a plan that does not apply is reported with the step, the action and the first false
condition), effects applied with delete-before-add semantics (an atom both deleted and added is
true afterwards), conditional (``when``) and universal (``forall``) effects expanded over the
objects.  Numeric effects (action costs) are ignored.  It is independent of ``hddl.verify``,
which checks plans against HTN decompositions.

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

import hddl
from hddl import (
    Action,
    And,
    Atom,
    Const,
    Domain,
    Equals,
    Exists,
    Forall,
    Imply,
    Not,
    Or,
    Parameter,
    Problem,
    Var,
    When,
)

__all__ = ["GroundAtom", "RenderError", "State", "Step", "World", "simulate"]

#: a ground atom: (predicate key, argument keys...), all case-folded
GroundAtom = tuple[str, ...]
State = frozenset[GroundAtom]


class RenderError(ValueError):
    """A plan, domain or problem that cannot be rendered; the message says which step and why."""


def _key(name: str) -> str:
    return name.casefold()


def _type_names(t: object) -> tuple[str, ...]:
    if t is None:
        return ("object",)
    if isinstance(t, hddl.Either):
        return tuple(t.types)
    return (str(t),)


@dataclass(frozen=True)
class Step:
    """One applied action: its position, the action (domain spelling), arguments (problem
    spelling) and the state after it."""

    index: int
    action: str
    args: tuple[str, ...]
    state: State


class World:
    """Objects, types and grounded actions of one domain/problem pair."""

    def __init__(self, domain: Domain, problem: Problem) -> None:
        self.domain = domain
        self.problem = problem
        # object key -> (spelling, declared type)
        self.objects: dict[str, tuple[str, str]] = {}
        for p in (*domain.constants, *problem.objects):
            names = _type_names(p.type)
            self.objects.setdefault(_key(p.name), (p.name, names[0]))
        self._pred_spelling = {_key(p.name): p.name for p in domain.predicates}
        self._parents: dict[str, set[str]] = {}
        for t in domain.types:
            for parent in _type_names(t.parent):
                self._parents.setdefault(_key(t.name), set()).add(_key(parent))
        self._actions = {_key(a.name): a for a in domain.actions}

    # ---------------------------------------------------------------------------------------
    # naming

    def obj(self, name: str) -> str:
        """The problem's spelling of object ``name`` (any case)."""
        entry = self.objects.get(_key(name))
        return entry[0] if entry else name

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
        t, ancestor = _key(t), _key(ancestor)
        if ancestor == "object" or t == ancestor:
            return True
        seen: set[str] = set()
        todo = [t]
        while todo:
            cur = todo.pop()
            for parent in self._parents.get(cur, ()):
                if parent == ancestor:
                    return True
                if parent not in seen:
                    seen.add(parent)
                    todo.append(parent)
        return False

    def objects_of(self, type_ref: object) -> list[str]:
        """Object keys of a parameter's type, in declaration order."""
        wanted = _type_names(type_ref)
        return [
            k for k, (_, t) in self.objects.items() if any(self.is_subtype(t, w) for w in wanted)
        ]

    # ---------------------------------------------------------------------------------------
    # states

    def initial_state(self) -> State:
        atoms: set[GroundAtom] = set()
        for fact in self.problem.init:
            if isinstance(fact, Atom):
                atoms.add((_key(fact.predicate), *(_key(str(a)) for a in fact.args)))
        return frozenset(atoms)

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
            obj_type = self.objects[k][1]
            if not any(self.is_subtype(obj_type, t) for t in _type_names(param.type)):
                raise RenderError(
                    f"{where}: {arg} is a {obj_type}, but {param.name} must be "
                    f"{' or '.join(_type_names(param.type))}"
                )
            binding[_key(param.name)] = k
        if action.precondition is not None:
            false = self._first_false(action.precondition, state, binding)
            if false is not None:
                raise RenderError(f"{where}: precondition not satisfied: {false} is false")
        adds: set[GroundAtom] = set()
        dels: set[GroundAtom] = set()
        if action.effect is not None:
            self._effects(action.effect, state, binding, adds, dels)
        return frozenset((state - dels) | adds)

    # ---------------------------------------------------------------------------------------
    # formulas

    def _term(self, t: object, binding: Mapping[str, str]) -> str:
        if isinstance(t, Var):
            k = _key(t.name)
            if k not in binding:
                raise RenderError(f"free variable {t.name} in an action")
            return binding[k]
        if isinstance(t, Const):
            return _key(t.name)
        return _key(str(t))

    def _ground(self, atom: Atom, binding: Mapping[str, str]) -> GroundAtom:
        return (_key(atom.predicate), *(self._term(a, binding) for a in atom.args))

    def _bindings(
        self, params: Sequence[Parameter], binding: Mapping[str, str]
    ) -> Iterable[dict[str, str]]:
        out: list[dict[str, str]] = [dict(binding)]
        for p in params:
            out = [{**b, _key(p.name): o} for b in out for o in self.objects_of(p.type)]
        return out

    def holds(self, f: object, state: State, binding: Mapping[str, str]) -> bool:
        """Whether formula ``f`` is true in ``state`` under ``binding`` (variable key -> object)."""
        return self._first_false(f, state, binding) is None

    def _first_false(self, f: object, state: State, binding: Mapping[str, str]) -> str | None:
        """``None`` when ``f`` holds, else a readable part of it that is false."""
        if isinstance(f, Atom):
            g = self._ground(f, binding)
            return None if g in state else self.spell(g)
        if isinstance(f, Equals):
            left, right = self._term(f.left, binding), self._term(f.right, binding)
            return None if left == right else f"(= {self.obj(left)} {self.obj(right)})"
        if isinstance(f, Not):
            inner = f.arg
            if self._first_false(inner, state, binding) is None:
                if isinstance(inner, Atom):
                    return f"(not {self.spell(self._ground(inner, binding))})"
                if isinstance(inner, Equals):
                    left = self.obj(self._term(inner.left, binding))
                    right = self.obj(self._term(inner.right, binding))
                    return f"(not (= {left} {right}))"
                return f"(not {inner!r})"
            return None
        if isinstance(f, And):
            for a in f.args:
                bad = self._first_false(a, state, binding)
                if bad is not None:
                    return bad
            return None
        if isinstance(f, Or):
            if any(self._first_false(a, state, binding) is None for a in f.args):
                return None
            return f"(or {' '.join(map(repr, f.args))})"
        if isinstance(f, Imply):
            if self._first_false(f.antecedent, state, binding) is not None:
                return None
            return self._first_false(f.consequent, state, binding)
        if isinstance(f, Exists):
            for b in self._bindings(f.parameters, binding):
                if self._first_false(f.body, state, b) is None:
                    return None
            return f"{f!r}"
        if isinstance(f, Forall):
            for b in self._bindings(f.parameters, binding):
                bad = self._first_false(f.body, state, b)
                if bad is not None:
                    return bad
            return None
        raise RenderError(f"unsupported condition {type(f).__name__} in an action")

    def _effects(
        self,
        e: object,
        state: State,
        binding: Mapping[str, str],
        adds: set[GroundAtom],
        dels: set[GroundAtom],
    ) -> None:
        if isinstance(e, Atom):
            adds.add(self._ground(e, binding))
        elif isinstance(e, Not) and isinstance(e.arg, Atom):
            dels.add(self._ground(e.arg, binding))
        elif isinstance(e, And):
            for a in e.args:
                self._effects(a, state, binding, adds, dels)
        elif isinstance(e, Forall):
            for b in self._bindings(e.parameters, binding):
                self._effects(e.body, state, b, adds, dels)
        elif isinstance(e, When):
            # conditions are evaluated in the state before the action
            if self.holds(e.condition, state, binding):
                self._effects(e.effect, state, binding, adds, dels)
        elif type(e).__name__ == "Increase":
            return  # numeric fluents (action costs) are not drawn
        else:
            raise RenderError(f"unsupported effect {type(e).__name__} in an action")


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
