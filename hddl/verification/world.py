"""A lifted world model for checking plans: objects and types, states, formulas and effects.

Written for the verifier alone (nothing here is shared with the planner, so a planner bug cannot
hide behind the same bug in the checker).  Names are compared case-folded (HDDL is
case-insensitive); a ground atom is a tuple ``(predicate, arg, ...)`` of case-folded names; a
state is a frozenset of them plus a dict of numeric fluent values.

>>> from hddl.ast import Atom, Const, Domain, Parameter, Problem
>>> w = World(Domain("d", types=()), Problem("p", "d", objects=(Parameter("A", "block"),)))
>>> w.holds(Atom("clear", (Const("a"),)), State(frozenset({("clear", "a")})), {})
True
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from ..ast import (
    And,
    Atom,
    BinaryOp,
    Comparison,
    Const,
    Domain,
    Equals,
    Exists,
    Forall,
    Formula,
    FunctionTerm,
    Imply,
    Increase,
    Not,
    Number,
    NumericAssign,
    NumericExpr,
    Or,
    Parameter,
    Problem,
    Term,
    TypeRef,
    Var,
    When,
    key,
    type_names,
)

__all__ = ["GroundAtom", "State", "StateLog", "Unbound", "World"]

GroundAtom = tuple[str, ...]
Binding = Mapping[str, str]
Fluent = tuple[str, ...]


class Unbound(Exception):
    """A formula mentions a variable the binding does not give a value."""

    def __init__(self, var: str) -> None:
        super().__init__(var)
        self.var = var


@dataclass(frozen=True, slots=True)
class State:
    """Facts (case-folded ground atoms) and numeric fluent values."""

    facts: frozenset[GroundAtom]
    numbers: Mapping[Fluent, float] = field(default_factory=dict)


class StateLog:
    """The states of a plan's execution, indexable like a list but stored as differences with a
    full state every ``every`` steps (long plans over large states would not fit otherwise).

    >>> log = StateLog(State(frozenset({("p",)})))
    >>> log.append(State(frozenset({("q",)})))
    >>> len(log), sorted(log[0].facts), sorted(log[1].facts)
    (2, [('p',)], [('q',)])
    """

    def __init__(self, initial: State, every: int = 32) -> None:
        self._every = every
        self._checkpoints: dict[int, State] = {0: initial}
        self._deltas: list[tuple[frozenset[GroundAtom], frozenset[GroundAtom], Mapping[Fluent, float]]] = []
        self._last = initial
        self._cached: tuple[int, State] = (0, initial)

    def __len__(self) -> int:
        return len(self._deltas) + 1

    def append(self, state: State) -> None:
        old = self._last
        self._deltas.append((state.facts - old.facts, old.facts - state.facts, state.numbers))
        self._last = state
        if len(self._deltas) % self._every == 0:
            self._checkpoints[len(self._deltas)] = state

    def __getitem__(self, i: int) -> State:
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(i)
        if i == n - 1:
            return self._last
        base = (i // self._every) * self._every
        start, state = base, self._checkpoints[base]
        ci, cs = self._cached
        if start <= ci <= i:
            start, state = ci, cs
        if start == i:
            return state
        facts = set(state.facts)
        for added, removed, _ in self._deltas[start:i]:
            facts -= removed
            facts |= added
        out = State(frozenset(facts), self._deltas[i - 1][2])
        self._cached = (i, out)
        return out


class World:
    """Objects, types and the semantics of formulas and effects for one domain/problem pair."""

    def __init__(self, domain: Domain, problem: Problem) -> None:
        self.domain = domain
        self.problem = problem
        parents: dict[str, set[str]] = {}
        for decl in domain.types:
            ps = parents.setdefault(key(decl.name), set())
            for parent in type_names(decl.parent):
                if key(parent) != key(decl.name):
                    ps.add(key(parent))
        self._parents = parents
        self._ancestors: dict[str, frozenset[str]] = {}
        #: case-folded object name -> (spelling, set of case-folded types incl. ancestors)
        self.objects: dict[str, tuple[str, frozenset[str]]] = {}
        for p in (*domain.constants, *problem.objects):
            k = key(p.name)
            types: set[str] = set(self.objects[k][1]) if k in self.objects else set()
            for t in type_names(p.type):
                types |= self.ancestors(t)
            self.objects[k] = (self.objects[k][0] if k in self.objects else p.name, frozenset(types))
        self._by_type: dict[str, tuple[str, ...]] = {}

    # ---------------------------------------------------------------- types and objects

    def ancestors(self, type_name: str) -> frozenset[str]:
        """The case-folded type and all its supertypes, always including ``object``."""
        k = key(type_name)
        got = self._ancestors.get(k)
        if got is not None:
            return got
        seen = {k, "object"}
        todo = [k]
        while todo:
            for p in self._parents.get(todo.pop(), ()):
                if p not in seen:
                    seen.add(p)
                    todo.append(p)
        out = frozenset(seen)
        self._ancestors[k] = out
        return out

    def is_object(self, name: str) -> bool:
        return key(name) in self.objects

    def has_type(self, obj: str, t: TypeRef) -> bool:
        """True when the object ``obj`` (any spelling) is of one of the types ``t`` admits."""
        info = self.objects.get(key(obj))
        if info is None:
            return False
        return any(key(n) in info[1] for n in type_names(t))

    def objects_of(self, t: TypeRef) -> tuple[str, ...]:
        """Case-folded names of the objects of type ``t``, in declaration order."""
        names = type_names(t)
        cache_key = "|".join(sorted(key(n) for n in names))
        got = self._by_type.get(cache_key)
        if got is None:
            got = tuple(o for o, (_, ts) in self.objects.items() if any(key(n) in ts for n in names))
            self._by_type[cache_key] = got
        return got

    def spelling(self, obj: str) -> str:
        info = self.objects.get(key(obj))
        return info[0] if info else obj

    # ---------------------------------------------------------------- states

    def initial_state(self) -> State:
        facts: set[GroundAtom] = set()
        numbers: dict[Fluent, float] = {}
        for item in self.problem.init:
            if isinstance(item, Atom):
                facts.add((key(item.predicate), *(key(a.name) for a in item.args)))
            elif isinstance(item, NumericAssign):
                value = self._number(item.value, State(frozenset(), numbers), {})
                if value is not None:
                    numbers[self._fluent(item.fluent, {})] = value
        return State(frozenset(facts), numbers)

    # ---------------------------------------------------------------- terms

    @staticmethod
    def value(term: Term, binding: Binding) -> str:
        """The case-folded object a term denotes under ``binding``."""
        if isinstance(term, Var):
            v = binding.get(key(term.name))
            if v is None:
                raise Unbound(term.name)
            return v
        return key(term.name)

    def ground(self, atom: Atom, binding: Binding) -> GroundAtom:
        return (key(atom.predicate), *(self.value(a, binding) for a in atom.args))

    def _fluent(self, f: FunctionTerm, binding: Binding) -> Fluent:
        return (key(f.name), *(self.value(a, binding) for a in f.args))

    def _number(self, e: NumericExpr, state: State, binding: Binding) -> float | None:
        if isinstance(e, Number):
            return float(e.value)
        if isinstance(e, FunctionTerm):
            return state.numbers.get(self._fluent(e, binding))
        left = self._number(e.left, state, binding)
        right = self._number(e.right, state, binding)
        if left is None or right is None:
            return None
        if e.op == "+":
            return left + right
        if e.op == "-":
            return left - right
        if e.op == "*":
            return left * right
        if e.op == "/":
            return None if right == 0 else left / right
        return None

    # ---------------------------------------------------------------- formulas

    def assignments(self, params: tuple[Parameter, ...], binding: Binding) -> Iterator[dict[str, str]]:
        """Every extension of ``binding`` to the quantified ``params`` (by their types)."""
        domains = [self.objects_of(p.type) for p in params]

        def rec(i: int, cur: dict[str, str]) -> Iterator[dict[str, str]]:
            if i == len(params):
                yield cur
                return
            name = key(params[i].name)
            for o in domains[i]:
                nxt = dict(cur)
                nxt[name] = o
                yield from rec(i + 1, nxt)

        yield from rec(0, dict(binding))

    def holds(self, f: Formula | None, state: State, binding: Binding) -> bool:
        """Truth of a precondition or goal formula (closed world)."""
        if f is None:
            return True
        if isinstance(f, Atom):
            return self.ground(f, binding) in state.facts
        if isinstance(f, Equals):
            return self.value(f.left, binding) == self.value(f.right, binding)
        if isinstance(f, Not):
            return not self.holds(f.arg, state, binding)
        if isinstance(f, And):
            return all(self.holds(a, state, binding) for a in f.args)
        if isinstance(f, Or):
            return any(self.holds(a, state, binding) for a in f.args)
        if isinstance(f, Imply):
            return not self.holds(f.antecedent, state, binding) or self.holds(
                f.consequent, state, binding
            )
        if isinstance(f, Exists):
            return any(self.holds(f.body, state, b) for b in self.assignments(f.parameters, binding))
        if isinstance(f, Forall):
            return all(self.holds(f.body, state, b) for b in self.assignments(f.parameters, binding))
        if isinstance(f, Comparison):
            left = self._number(f.left, state, binding)
            right = self._number(f.right, state, binding)
            if left is None or right is None:
                return False
            return {
                "<": left < right,
                "<=": left <= right,
                ">": left > right,
                ">=": left >= right,
                "=": left == right,
            }.get(f.op, False)
        # effects (When, Increase) are not conditions; an effect in a precondition is the
        # validator's finding, here it simply does not constrain anything
        return True

    def failing_parts(self, f: Formula | None, state: State, binding: Binding) -> list[str]:
        """The top-level conjuncts of ``f`` that are false (of a ``forall``: those of its first
        failing instance), rendered with objects for variables."""
        if f is None:
            return []
        if isinstance(f, And):
            out: list[str] = []
            for a in f.args:
                out.extend(self.failing_parts(a, state, binding))
            return out
        if isinstance(f, Forall):
            # the first instance that fails says more than the whole quantifier
            try:
                for b in self.assignments(f.parameters, binding):
                    inner = self.failing_parts(f.body, state, b)
                    if inner:
                        return inner
                return []
            except Unbound:
                return [self.render(f, binding)]
        try:
            ok = self.holds(f, state, binding)
        except Unbound:
            ok = False
        return [] if ok else [self.render(f, binding)]

    # ---------------------------------------------------------------- effects

    def apply(self, effect: Formula | None, state: State, binding: Binding) -> State:
        """The successor state: conditions read the old state, deletes before adds (an atom
        both added and deleted stays true), numeric updates read old values."""
        adds: set[GroundAtom] = set()
        dels: set[GroundAtom] = set()
        updates: list[tuple[Fluent, str, float]] = []
        self._collect(effect, state, binding, adds, dels, updates)
        facts = (state.facts - dels) | adds
        if not updates:
            return State(frozenset(facts), state.numbers)
        numbers = dict(state.numbers)
        for fluent, op, amount in updates:
            old = state.numbers.get(fluent, 0.0)
            if op == "assign":
                numbers[fluent] = amount
            elif op == "increase":
                numbers[fluent] = numbers.get(fluent, old) + amount
            elif op == "decrease":
                numbers[fluent] = numbers.get(fluent, old) - amount
            elif op == "scale-up":
                numbers[fluent] = numbers.get(fluent, old) * amount
            elif op == "scale-down" and amount != 0:
                numbers[fluent] = numbers.get(fluent, old) / amount
        return State(frozenset(facts), numbers)

    def _collect(
        self,
        e: Formula | None,
        state: State,
        binding: Binding,
        adds: set[GroundAtom],
        dels: set[GroundAtom],
        updates: list[tuple[Fluent, str, float]],
    ) -> None:
        if e is None:
            return
        if isinstance(e, Atom):
            adds.add(self.ground(e, binding))
        elif isinstance(e, Not):
            if isinstance(e.arg, Atom):
                dels.add(self.ground(e.arg, binding))
        elif isinstance(e, And):
            for a in e.args:
                self._collect(a, state, binding, adds, dels, updates)
        elif isinstance(e, Forall):
            for b in self.assignments(e.parameters, binding):
                self._collect(e.body, state, b, adds, dels, updates)
        elif isinstance(e, When):
            if self.holds(e.condition, state, binding):
                self._collect(e.effect, state, binding, adds, dels, updates)
        elif isinstance(e, Increase):
            amount = self._number(e.amount, state, binding)
            if amount is not None:
                updates.append((self._fluent(e.fluent, binding), e.op, amount))

    # ---------------------------------------------------------------- rendering

    def render(self, f: Formula | Term | NumericExpr, binding: Binding) -> str:
        """HDDL text of ``f`` with bound variables replaced by the objects' spellings."""
        r = self.render
        if isinstance(f, Var):
            v = binding.get(key(f.name))
            return self.spelling(v) if v is not None else f.name
        if isinstance(f, Const):
            return f.name
        if isinstance(f, Atom):
            return "(" + " ".join([f.predicate, *(r(a, binding) for a in f.args)]) + ")"
        if isinstance(f, Equals):
            return f"(= {r(f.left, binding)} {r(f.right, binding)})"
        if isinstance(f, Not):
            return f"(not {r(f.arg, binding)})"
        if isinstance(f, And):
            return "(and " + " ".join(r(a, binding) for a in f.args) + ")" if f.args else "(and)"
        if isinstance(f, Or):
            return "(or " + " ".join(r(a, binding) for a in f.args) + ")"
        if isinstance(f, Imply):
            return f"(imply {r(f.antecedent, binding)} {r(f.consequent, binding)})"
        if isinstance(f, (Exists, Forall)):
            word = "exists" if isinstance(f, Exists) else "forall"
            params = " ".join(
                p.name if p.type is None else f"{p.name} - {' '.join(type_names(p.type))}"
                for p in f.parameters
            )
            inner = {k: v for k, v in binding.items() if k not in {key(p.name) for p in f.parameters}}
            return f"({word} ({params}) {r(f.body, inner)})"
        if isinstance(f, When):
            return f"(when {r(f.condition, binding)} {r(f.effect, binding)})"
        if isinstance(f, Comparison):
            return f"({f.op} {r(f.left, binding)} {r(f.right, binding)})"
        if isinstance(f, Number):
            return str(f.value)
        if isinstance(f, FunctionTerm):
            return "(" + " ".join([f.name, *(r(a, binding) for a in f.args)]) + ")"
        if isinstance(f, BinaryOp):
            return f"({f.op} {r(f.left, binding)} {r(f.right, binding)})"
        if isinstance(f, Increase):
            return f"({f.op} {r(f.fluent, binding)} {r(f.amount, binding)})"
        return repr(f)  # pragma: no cover - all node types handled above
