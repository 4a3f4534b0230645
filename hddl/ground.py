"""Reachability-pruned grounding of an HDDL domain and problem into integer form.

The grounder turns the lifted AST into a :class:`GroundModel` the search works on:

* facts are interned to bit positions; a state is a Python ``int`` used as a bitset;
* predicates that no action changes are *static*: they are evaluated while grounding and never
  become bits;
* actions are instantiated by a join of their positive preconditions against the facts that are
  reachable in the delete relaxation (computed to a fixpoint), then their full preconditions are
  simplified against the static facts (equality, negation, ``forall``/``exists`` expanded over the
  objects, disjunction and implication kept as small formula trees);
* methods are instantiated bottom-up by a join over the ground instances of their subtasks and
  their positive preconditions, iterated to a fixpoint over the compound tasks (a method whose
  subtasks cannot be refined is never built); a method precondition becomes a hidden leading
  primitive (as PANDA compiles it), ordered before every other subtask;
* the initial network is the single method of an artificial top task (its ``:parameters`` are the
  method's free variables), so existentially bound network parameters are grounded like any other;
* finally top-down reachability from the top task, relaxed reachability of the remaining actions
  and bottom-up removal of unrefinable tasks are iterated until nothing changes.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (p))
...   (:task t) (:method m :parameters () :task (t) :ordered-subtasks (a))
...   (:action a :parameters () :precondition () :effect (p)))''')
>>> p = hddl.parse_problem('(define (problem q) (:domain d) (:htn :subtasks (t)) (:init))')
>>> g = ground(d, p)
>>> [a.name for a in g.actions], [t.name for t in g.tasks]
(['a'], ['__top', 't'])
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

from . import ast
from .ast import key
from .source import Span

__all__ = [
    "GroundAction",
    "GroundError",
    "GroundMethod",
    "GroundModel",
    "GroundTask",
    "GroundTimeout",
    "Structure",
    "eval_formula",
    "ground",
]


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


# --------------------------------------------------------------------------------------------
# lifted helpers

TOP_NAME = "__top"
PREC_PREFIX = "__method_precondition_"

# a term compiled against a variable list: ("v", index) or ("c", object index)
CTerm = tuple[str, int]


class _Relation:
    """A set of argument tuples with lazily built hash indexes on bound positions."""

    __slots__ = ("indexes", "rows", "seen")

    def __init__(self) -> None:
        self.rows: list[tuple[int, ...]] = []
        self.seen: set[tuple[int, ...]] = set()
        self.indexes: dict[tuple[int, ...], dict[tuple[int, ...], list[tuple[int, ...]]]] = {}

    def add(self, row: tuple[int, ...]) -> bool:
        if row in self.seen:
            return False
        self.seen.add(row)
        self.rows.append(row)
        for positions, index in self.indexes.items():
            index.setdefault(tuple(row[i] for i in positions), []).append(row)
        return True

    def lookup(self, positions: tuple[int, ...], values: tuple[int, ...]) -> list[tuple[int, ...]]:
        if not positions:
            return self.rows
        index = self.indexes.get(positions)
        if index is None:
            index = {}
            for row in self.rows:
                index.setdefault(tuple(row[i] for i in positions), []).append(row)
            self.indexes[positions] = index
        return index.get(values, [])

    def __len__(self) -> int:
        return len(self.rows)


@dataclass(slots=True)
class _Literal:
    """A relational atom in a join: relation key and compiled terms."""

    rel: str
    terms: tuple[CTerm, ...]


class _Deadline:
    __slots__ = ("count", "deadline")

    def __init__(self, deadline: float) -> None:
        self.deadline = deadline
        self.count = 0

    def tick(self) -> None:
        self.count += 1
        if self.count & 0xFF == 0 and time.monotonic() > self.deadline:
            raise GroundTimeout

    def check(self) -> None:
        if time.monotonic() > self.deadline:
            raise GroundTimeout


class _Grounder:
    def __init__(self, domain: ast.Domain, problem: ast.Problem, deadline: float) -> None:
        self.domain = domain
        self.problem = problem
        self.clock = _Deadline(deadline)
        # objects: domain constants first, then problem objects (first declaration wins)
        self.obj_names: list[str] = []
        self.obj_index: dict[str, int] = {}
        declared: list[tuple[int, ast.TypeRef]] = []
        for p in (*domain.constants, *problem.objects):
            k = key(p.name)
            if k in self.obj_index:
                idx = self.obj_index[k]
            else:
                idx = len(self.obj_names)
                self.obj_index[k] = idx
                self.obj_names.append(p.name)
            declared.append((idx, p.type))
        # type hierarchy: type -> parents
        parents: dict[str, set[str]] = {"object": set()}
        for td in domain.types:
            ps = parents.setdefault(key(td.name), set())
            for t in ast.type_names(td.parent):
                if key(t) != key(td.name):
                    ps.add(key(t))
                    parents.setdefault(key(t), set())
        self.known_types = set(parents)

        def ancestors(t: str) -> set[str]:
            out = {t, "object"}
            todo = [t]
            while todo:
                for q in parents.get(todo.pop(), ()):
                    if q not in out:
                        out.add(q)
                        todo.append(q)
            return out

        members: dict[str, set[int]] = {"object": set(range(len(self.obj_names)))}
        for idx, tref in declared:
            for t in ast.type_names(tref):
                for a in ancestors(key(t)):
                    members.setdefault(a, set()).add(idx)
        self.type_members: dict[str, tuple[int, ...]] = {
            t: tuple(sorted(s)) for t, s in members.items()
        }
        self.type_sets: dict[str, frozenset[int]] = {
            t: frozenset(s) for t, s in members.items()
        }
        # name tables
        self.actions = {key(a.name): a for a in domain.actions}
        self.tasks = {key(t.name): t for t in domain.tasks}
        self.predicates = {key(p.name): p for p in domain.predicates}
        # static predicates: never in an action effect
        changed: set[str] = set()
        for act in domain.actions:
            for atom, _ in _effect_atoms(act.effect):
                changed.add(key(atom.predicate))
        self.fluent_preds = changed
        self.init_facts: dict[str, set[tuple[int, ...]]] = {}
        for f in problem.init:
            if isinstance(f, ast.NumericAssign):
                continue
            row = tuple(self._object(t, "the initial state") for t in f.args)
            self.init_facts.setdefault(key(f.predicate), set()).add(row)

    # -- names ---------------------------------------------------------------------------

    def _object(self, t: ast.Term, where: str) -> int:
        if isinstance(t, ast.Var):
            raise GroundError(
                f"variable {t.name} in {where}, where only objects are allowed", t.span
            )
        idx = self.obj_index.get(key(t.name))
        if idx is None:
            raise GroundError(f"undeclared object or constant {t.name!r} in {where}", t.span)
        return idx

    def domain_of(self, tref: ast.TypeRef) -> tuple[int, ...]:
        names = ast.type_names(tref)
        if len(names) == 1:
            return self.type_members.get(key(names[0]), ())
        s: set[int] = set()
        for n in names:
            s.update(self.type_members.get(key(n), ()))
        return tuple(sorted(s))

    def compile_terms(
        self, terms: Sequence[ast.Term], var_index: dict[str, int], where: str
    ) -> tuple[CTerm, ...]:
        out: list[CTerm] = []
        for t in terms:
            if isinstance(t, ast.Var):
                i = var_index.get(key(t.name))
                if i is None:
                    raise GroundError(f"undeclared variable {t.name} in {where}", t.span)
                out.append(("v", i))
            else:
                out.append(("c", self._object(t, where)))
        return tuple(out)

    # -- joins ---------------------------------------------------------------------------

    def join(
        self,
        domains: Sequence[tuple[int, ...]],
        literals: Sequence[_Literal],
        relations: dict[str, _Relation],
        bound: Sequence[int] | None = None,
    ) -> list[tuple[int, ...]]:
        """All bindings of the variables (``domains[i]`` the objects variable ``i`` may take)
        under which every literal's tuple is in its relation.  ``bound`` pre-binds variables
        (-1 = free)."""
        n = len(domains)
        binding = list(bound) if bound is not None else [-1] * n
        dom_sets = [frozenset(d) for d in domains]
        for i, v in enumerate(binding):
            if v >= 0 and v not in dom_sets[i]:
                return []
        # greedy static join order: most bound positions, then smallest relation
        order: list[tuple[_Literal, tuple[int, ...], tuple[CTerm, ...]]] = []
        is_bound = [v >= 0 for v in binding]
        remaining = list(literals)
        while remaining:
            best = min(
                remaining,
                key=lambda lit: (
                    -sum(1 for t in lit.terms if t[0] == "c" or is_bound[t[1]]),
                    len(relations[lit.rel]) if lit.rel in relations else 0,
                ),
            )
            remaining.remove(best)
            positions = tuple(
                i for i, t in enumerate(best.terms) if t[0] == "c" or is_bound[t[1]]
            )
            order.append((best, positions, best.terms))
            for t in best.terms:
                if t[0] == "v":
                    is_bound[t[1]] = True
        free = [i for i in range(n) if not is_bound[i]]
        empty = _Relation()
        clock = self.clock
        # per join step: relation, lookup positions and where the values come from, the first
        # occurrences of new variables (bound from the row) and their repeats (checked)
        steps: list[
            tuple[_Relation, tuple[int, ...], list[CTerm], list[tuple[int, int]], list[tuple[int, int]]]
        ] = []
        known = [v >= 0 for v in binding]
        for lit, positions, terms in order:
            sources = [terms[k] for k in positions]
            binds: list[tuple[int, int]] = []
            repeats: list[tuple[int, int]] = []
            for k, t in enumerate(terms):
                if t[0] == "v" and k not in positions:
                    if known[t[1]]:
                        repeats.append((k, t[1]))
                    else:
                        known[t[1]] = True
                        binds.append((k, t[1]))
            steps.append((relations.get(lit.rel, empty), positions, sources, binds, repeats))
        out: list[tuple[int, ...]] = []
        last = len(steps)
        free_domains = [domains[k] for k in free]

        def rec(depth: int) -> None:
            if depth == last:
                if not free:
                    out.append(tuple(binding))
                    return
                for combo in itertools.product(*free_domains):
                    clock.tick()
                    for k, v in zip(free, combo, strict=True):
                        binding[k] = v
                    out.append(tuple(binding))
                for k in free:
                    binding[k] = -1
                return
            rel, positions, sources, binds, repeats = steps[depth]
            values = tuple(t[1] if t[0] == "c" else binding[t[1]] for t in sources)
            for row in rel.lookup(positions, values):
                clock.tick()
                ok = True
                for k, vi in binds:
                    v = row[k]
                    if v not in dom_sets[vi]:
                        ok = False
                        break
                    binding[vi] = v
                if ok:
                    for k, vi in repeats:
                        if row[k] != binding[vi]:
                            ok = False
                            break
                if ok:
                    rec(depth + 1)  # noqa: F821 (deleted after the join)
                for _, vi in binds:
                    binding[vi] = -1

        rec(0)
        del rec  # the closure refers to itself: break the cycle, or only the cyclic GC frees it
        return out


def _effect_atoms(e: ast.Formula | None, positive: bool = True) -> Iterator[tuple[ast.Atom, bool]]:
    """Every atom an effect adds (True) or deletes (False), ignoring conditions."""
    if e is None:
        return
    if isinstance(e, ast.Atom):
        yield e, positive
    elif isinstance(e, ast.Not):
        yield from _effect_atoms(e.arg, not positive)
    elif isinstance(e, ast.And):
        for a in e.args:
            yield from _effect_atoms(a, positive)
    elif isinstance(e, ast.Forall):
        yield from _effect_atoms(e.body, positive)
    elif isinstance(e, ast.When):
        yield from _effect_atoms(e.effect, positive)


def _positive_atoms(f: ast.Formula | None) -> list[ast.Atom]:
    """Positive atoms that every satisfying assignment needs (top-level conjuncts only)."""
    out: list[ast.Atom] = []
    for c in ast.conjuncts(f):
        if isinstance(c, ast.Atom):
            out.append(c)
    return out


def _gf_not(f: GF) -> GF:
    if f is True:
        return False
    if f is False:
        return True
    assert isinstance(f, tuple)
    if f[0] == "lit":
        return ("lit", f[1], not f[2])  # type: ignore[return-value,arg-type]
    parts = f[1]
    assert isinstance(parts, tuple)
    return ("or" if f[0] == "and" else "and", tuple(_gf_not(p) for p in parts))


def _gf_join(op: str, parts: Sequence[GF]) -> GF:
    """``and``/``or`` of ground formulas, flattened, with ``True``/``False`` absorbed."""
    unit, zero = (True, False) if op == "and" else (False, True)
    out: list[GF] = []
    for p in parts:
        if p is zero:
            return zero
        if p is unit:
            continue
        assert isinstance(p, tuple)
        if p[0] == op:
            out.extend(p[1])  # type: ignore[arg-type]
        else:
            out.append(p)
    if not out:
        return unit
    if len(out) == 1:
        return out[0]
    return (op, tuple(out))


def _gf_and(parts: Sequence[GF]) -> GF:
    return _gf_join("and", parts)


def _gf_or(parts: Sequence[GF]) -> GF:
    return _gf_join("or", parts)


def _formula_vars(f: ast.Formula | None) -> set[str]:
    """Keys of the variables a formula mentions (bound ones included; over-approximation)."""
    out: set[str] = set()
    todo: list[object] = [f]
    while todo:
        x = todo.pop()
        if x is None:
            continue
        if isinstance(x, ast.Var):
            out.add(key(x.name))
        elif isinstance(x, (ast.Atom, ast.Subtask)):
            todo.extend(x.args)
        elif isinstance(x, ast.Equals):
            todo.extend((x.left, x.right))
        elif isinstance(x, (ast.Not,)):
            todo.append(x.arg)
        elif isinstance(x, (ast.And, ast.Or)):
            todo.extend(x.args)
        elif isinstance(x, ast.Imply):
            todo.extend((x.antecedent, x.consequent))
        elif isinstance(x, (ast.Exists, ast.Forall)):
            todo.append(x.body)
        elif isinstance(x, ast.When):
            todo.extend((x.condition, x.effect))
    return out


def _sortof_test(
    pos: int, members: frozenset[int], neg: bool
) -> Callable[[tuple[int, ...]], bool]:
    def test(b: tuple[int, ...]) -> bool:
        return ((b[pos] if pos >= 0 else -1 - pos) in members) == neg

    return test


def _false_test(fn: Callable[[tuple[int, ...]], GF]) -> Callable[[tuple[int, ...]], bool]:
    def test(b: tuple[int, ...]) -> bool:
        return fn(b) is False

    return test


def _const_true(_: tuple[int, ...]) -> GF:
    return True


def _const_false(_: tuple[int, ...]) -> GF:
    return False


def _masks(f: GF) -> tuple[int, int, tuple[GF, ...]] | None:
    """Split a ground formula into (pos, neg, extra); None when it is unsatisfiable."""
    if f is False:
        return None
    if f is True:
        return 0, 0, ()
    assert isinstance(f, tuple)
    parts: tuple[GF, ...] = f[1] if f[0] == "and" else (f,)  # type: ignore[assignment]
    pos = neg = 0
    extra: list[GF] = []
    for p in parts:
        assert isinstance(p, tuple)
        if p[0] == "lit":
            bit = p[1]
            assert isinstance(bit, int)
            if p[2]:
                pos |= 1 << bit
            else:
                neg |= 1 << bit
        else:
            extra.append(p)
    if pos & neg:
        return None
    return pos, neg, tuple(extra)


class _Instantiator:
    """Grounds formulas and effects once the reachable facts are known."""

    def __init__(self, g: _Grounder, reachable: dict[str, _Relation]) -> None:
        self.g = g
        self.fact_bit: dict[tuple[str, tuple[int, ...]], int] = {}
        self.fact_names: list[str] = []
        for pred in sorted(reachable):
            if pred not in g.fluent_preds:
                continue
            pname = g.predicates[pred].name if pred in g.predicates else pred
            for row in sorted(reachable[pred].rows):
                self.fact_bit[(pred, row)] = len(self.fact_names)
                self.fact_names.append(
                    f"({' '.join([pname, *(g.obj_names[i] for i in row)])})"
                )
        self.static = {p: rows for p, rows in g.init_facts.items() if p not in g.fluent_preds}

    def term(self, t: ast.Term, env: dict[str, int], where: str) -> int:
        if isinstance(t, ast.Var):
            v = env.get(key(t.name))
            if v is None:
                raise GroundError(f"undeclared variable {t.name} in {where}", t.span)
            return v
        return self.g._object(t, where)

    def formula(self, f: ast.Formula | None, env: dict[str, int], where: str) -> GF:
        if f is None:
            return True
        if isinstance(f, ast.Atom):
            pred = key(f.predicate)
            row = tuple(self.term(t, env, where) for t in f.args)
            if pred not in self.g.fluent_preds:
                return row in self.static.get(pred, ())
            bit = self.fact_bit.get((pred, row))
            return False if bit is None else ("lit", bit, True)
        if isinstance(f, ast.Equals):
            return self.term(f.left, env, where) == self.term(f.right, env, where)
        if isinstance(f, ast.Not):
            return _gf_not(self.formula(f.arg, env, where))
        if isinstance(f, ast.And):
            out: list[GF] = []
            for a in f.args:
                x = self.formula(a, env, where)
                if x is False:
                    return False
                out.append(x)
            return _gf_and(out)
        if isinstance(f, ast.Or):
            return _gf_or([self.formula(a, env, where) for a in f.args])
        if isinstance(f, ast.Imply):
            return _gf_or(
                [_gf_not(self.formula(f.antecedent, env, where)), self.formula(f.consequent, env, where)]
            )
        if isinstance(f, (ast.Exists, ast.Forall)):
            parts = [self.formula(f.body, e, where) for e in self._expand(f.parameters, env)]
            return _gf_or(parts) if isinstance(f, ast.Exists) else _gf_and(parts)
        if isinstance(f, ast.Comparison):
            raise GroundError(f"numeric conditions are not supported (in {where})", f.span)
        raise GroundError(f"unsupported condition {type(f).__name__} in {where}", f.span)

    def compile(
        self, f: ast.Formula | None, vindex: dict[str, int], width: int, where: str
    ) -> Callable[[tuple[int, ...]], GF]:
        """Compile a formula over variables at the binding positions ``vindex`` (the binding
        has ``width`` entries) into a function from a binding tuple to its ground formula."""
        if f is None:
            return _const_true
        if isinstance(f, ast.Atom):
            pred = key(f.predicate)
            terms = self.g.compile_terms(f.args, vindex, where)
            pos = tuple(t[1] if t[0] == "v" else -1 - t[1] for t in terms)
            if pred not in self.g.fluent_preds:
                rows = frozenset(self.static.get(pred, ()))
                if all(p < 0 for p in pos):
                    const = tuple(-1 - p for p in pos) in rows
                    return _const_true if const else _const_false
                return lambda b: tuple(b[p] if p >= 0 else -1 - p for p in pos) in rows
            fb = self.fact_bit

            def atom(b: tuple[int, ...]) -> GF:
                bit = fb.get((pred, tuple(b[p] if p >= 0 else -1 - p for p in pos)))
                return False if bit is None else ("lit", bit, True)

            return atom
        if isinstance(f, ast.Equals):
            lt, rt = self.g.compile_terms((f.left, f.right), vindex, where)
            lp = lt[1] if lt[0] == "v" else -1 - lt[1]
            rp = rt[1] if rt[0] == "v" else -1 - rt[1]
            return lambda b: (b[lp] if lp >= 0 else -1 - lp) == (b[rp] if rp >= 0 else -1 - rp)
        if isinstance(f, ast.Not):
            inner = self.compile(f.arg, vindex, width, where)
            return lambda b: _gf_not(inner(b))
        if isinstance(f, ast.And):
            parts = [self.compile(a, vindex, width, where) for a in f.args]

            def conj(b: tuple[int, ...]) -> GF:
                out: list[GF] = []
                for part in parts:
                    x = part(b)
                    if x is False:
                        return False
                    if x is not True:
                        out.append(x)
                return _gf_and(out)

            return conj
        if isinstance(f, ast.Or):
            ors = [self.compile(a, vindex, width, where) for a in f.args]
            return lambda b: _gf_or([p(b) for p in ors])
        if isinstance(f, ast.Imply):
            ante = self.compile(f.antecedent, vindex, width, where)
            cons = self.compile(f.consequent, vindex, width, where)
            return lambda b: _gf_or([_gf_not(ante(b)), cons(b)])
        if isinstance(f, (ast.Exists, ast.Forall)):
            vi = dict(vindex)
            for i, prm in enumerate(f.parameters):
                vi[key(prm.name)] = width + i
            body = self.compile(f.body, vi, width + len(f.parameters), where)
            doms = [self.g.domain_of(prm.type) for prm in f.parameters]
            combine = _gf_or if isinstance(f, ast.Exists) else _gf_and
            return lambda b: combine([body(b + c) for c in itertools.product(*doms)])
        if isinstance(f, ast.Comparison):
            raise GroundError(f"numeric conditions are not supported (in {where})", f.span)
        raise GroundError(f"unsupported condition {type(f).__name__} in {where}", f.span)

    def compile_constraints(
        self, m: ast.Method, vindex: dict[str, int], where: str
    ) -> Callable[[tuple[int, ...]], bool] | None:
        """Method ``:constraints`` ((in)equalities, ``sortof`` type tests) as a test that
        returns True when a binding violates them."""
        c = m.network.constraints
        if c is None:
            return None
        tests: list[Callable[[tuple[int, ...]], bool]] = []
        for part in ast.conjuncts(c):
            neg = False
            f = part
            if isinstance(f, ast.Not):
                neg, f = True, f.arg
            if (
                isinstance(f, ast.Atom)
                and key(f.predicate) in ("sortof", "type-of", "typeof")
                and len(f.args) == 2
                and isinstance(f.args[1], ast.Const)
            ):
                members = self.g.type_sets.get(key(f.args[1].name), frozenset())
                (t0,) = self.g.compile_terms(f.args[:1], vindex, where)
                tests.append(_sortof_test(t0[1] if t0[0] == "v" else -1 - t0[1], members, neg))
            else:
                tests.append(_false_test(self.compile(part, vindex, len(m.parameters), where)))

        def violated(b: tuple[int, ...]) -> bool:
            return any(t(b) for t in tests)

        return violated

    def _expand(
        self, params: Sequence[ast.Parameter], env: dict[str, int]
    ) -> Iterator[dict[str, int]]:
        doms = [self.g.domain_of(p.type) for p in params]
        for combo in itertools.product(*doms):
            e = dict(env)
            for p, v in zip(params, combo, strict=True):
                e[key(p.name)] = v
            yield e

    def effect(
        self,
        e: ast.Formula | None,
        env: dict[str, int],
        where: str,
        cond: GF,
        out: list[tuple[GF, int, int]],
    ) -> None:
        """Collect (condition, add, delete) triples."""
        if e is None:
            return
        if isinstance(e, ast.And):
            for a in e.args:
                self.effect(a, env, where, cond, out)
        elif isinstance(e, ast.Atom) or (isinstance(e, ast.Not) and isinstance(e.arg, ast.Atom)):
            atom = e if isinstance(e, ast.Atom) else e.arg
            assert isinstance(atom, ast.Atom)
            pred = key(atom.predicate)
            row = tuple(self.term(t, env, where) for t in atom.args)
            bit = self.fact_bit.get((pred, row))
            if bit is None:
                # adds of reachable actions are reachable; an unreachable delete is a no-op
                if isinstance(e, ast.Atom):
                    raise GroundError(f"internal: unreached add effect {atom!r} in {where}")
                return
            if isinstance(e, ast.Atom):
                out.append((cond, 1 << bit, 0))
            else:
                out.append((cond, 0, 1 << bit))
        elif isinstance(e, ast.Forall):
            for env2 in self._expand(e.parameters, env):
                self.effect(e.body, env2, where, cond, out)
        elif isinstance(e, ast.When):
            c = _gf_and([cond, self.formula(e.condition, env, where)])
            if c is not False:
                self.effect(e.effect, env, where, c, out)
        elif isinstance(e, ast.Increase):
            return  # action costs do not change the state
        else:
            raise GroundError(f"unsupported effect {type(e).__name__} in {where}", e.span)


# --------------------------------------------------------------------------------------------
# the pipeline


@dataclass(slots=True)
class _LiftedAction:
    action: ast.Action
    var_keys: list[str]
    domains: list[tuple[int, ...]]
    literals: list[_Literal]
    adds: list[tuple[str, tuple[CTerm, ...], list[ast.Parameter]]]


def _network_preds(
    net: ast.TaskNetwork, where: str
) -> tuple[list[int], tuple[frozenset[int], ...] | None]:
    """The order to list a network's subtasks in, and their predecessor sets in that order
    (``None`` when the network is totally ordered in that order)."""
    subs = net.subtasks
    n = len(subs)
    if net.ordered or n <= 1:
        return list(range(n)), None
    ids: dict[str, int] = {}
    for i, s in enumerate(subs):
        if s.id is not None:
            ids[key(s.id)] = i
    closure: list[set[int]] = [set() for _ in range(n)]
    for o in net.ordering:
        b, a = ids.get(key(o.before)), ids.get(key(o.after))
        if b is None or a is None:
            missing = o.before if b is None else o.after
            raise GroundError(
                f"ordering names an unknown subtask id {missing!r} in {where}", o.span
            )
        closure[a].add(b)
    changed = True
    while changed:
        changed = False
        for i in range(n):
            extra: set[int] = set()
            for j in closure[i]:
                extra |= closure[j]
            if not extra <= closure[i]:
                closure[i] |= extra
                changed = True
    if any(i in closure[i] for i in range(n)):
        raise GroundError(f"the ordering of {where} is cyclic", net.span)
    # a topological order, stable in source order
    order = sorted(range(n), key=lambda i: (len(closure[i]), i))
    if sorted(len(c) for c in closure) == list(range(n)):
        return order, None  # a total order
    pos = {old: new for new, old in enumerate(order)}
    return order, tuple(frozenset(pos[j] for j in closure[i]) for i in order)


_TASK_REL = "\x00task:"
_ACTION_REL = "\x00action:"

RawMethod = tuple[int, tuple[int, ...], GF]  # (lifted method index, binding, precondition)


class _TooMany(Exception):
    pass


@dataclass(slots=True)
class _LM:
    """A lifted method compiled for joins."""

    m: ast.Method
    var_keys: list[str]
    domains: list[tuple[int, ...]]
    literals: list[_Literal]
    head: tuple[CTerm, ...]
    sub_terms: list[tuple[str, tuple[CTerm, ...]]]
    preds: tuple[frozenset[int], ...] | None
    compound: set[str]
    pre: Callable[[tuple[int, ...]], GF]
    cons: Callable[[tuple[int, ...]], bool] | None


def _row(terms: tuple[CTerm, ...], b: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(b[t[1]] if t[0] == "v" else t[1] for t in terms)


def _bottom_up(
    g: _Grounder, lms: list[_LM], rels: dict[str, _Relation], limit: int
) -> list[RawMethod]:
    """Methods whose subtasks all have instances, to a fixpoint over the compound tasks; then
    the initial network over the instances found.  Raises _TooMany beyond ``limit``."""
    raw: list[RawMethod] = []
    seen_bindings: list[set[tuple[int, ...]]] = [set() for _ in lms]
    changed_tasks: set[str] | None = None
    domain_lms = lms[:-1]
    while True:
        new_tasks: set[str] = set()
        for li, lm in enumerate(domain_lms):
            if changed_tasks is not None and not (lm.compound & changed_tasks):
                continue
            seen = seen_bindings[li]
            pre_fn, cons_fn = lm.pre, lm.cons
            tk = key(lm.m.task)
            head_rel = rels[_TASK_REL + tk]
            for b in g.join(lm.domains, lm.literals, rels):
                if b in seen:
                    continue
                seen.add(b)
                g.clock.tick()
                pre_gf = pre_fn(b)
                if pre_gf is False or (cons_fn is not None and cons_fn(b)):
                    continue
                raw.append((li, b, pre_gf))
                if len(raw) > limit:
                    raise _TooMany
                if head_rel.add(_row(lm.head, b)):
                    new_tasks.add(tk)
        if not new_tasks:
            break
        changed_tasks = new_tasks
    top_li = len(lms) - 1
    top = lms[top_li]
    for b in g.join(top.domains, top.literals, rels):
        if top.cons is None or not top.cons(b):
            raw.append((top_li, b, True))
    return raw


def _top_down(
    g: _Grounder, lms: list[_LM], rels: dict[str, _Relation], limit: int
) -> list[RawMethod]:
    """Methods reachable from the initial network: each needed task instance binds its methods'
    head variables; the other variables are joined against the preconditions and the action
    subtasks, and enumerated over their types where nothing constrains them.  Unrefinable
    instances are removed later by the bottom-up pass of the pruning."""
    raw: list[RawMethod] = []
    by_task: dict[str, list[int]] = {}
    for li, lm in enumerate(lms[:-1]):
        by_task.setdefault(key(lm.m.task), []).append(li)
    local = [[lit for lit in lm.literals if not lit.rel.startswith(_TASK_REL)] for lm in lms]
    seen: set[tuple[str, tuple[int, ...]]] = set()
    todo: list[tuple[str, tuple[int, ...]]] = []

    def emit(li: int, b: tuple[int, ...], pre_gf: GF) -> None:
        raw.append((li, b, pre_gf))
        if len(raw) > limit:
            raise GroundError(
                f"grounding produced more than {limit} methods; the domain is too large to ground"
            )
        for k, terms in lms[li].sub_terms:
            if k in g.tasks:
                inst = (k, _row(terms, b))
                if inst not in seen:
                    seen.add(inst)
                    todo.append(inst)

    top_li = len(lms) - 1
    top = lms[top_li]
    for b in g.join(top.domains, local[top_li], rels):
        if top.cons is None or not top.cons(b):
            emit(top_li, b, True)
    while todo:
        k, args = todo.pop()
        for li in by_task.get(k, ()):
            lm = lms[li]
            bound = [-1] * len(lm.domains)
            ok = True
            for t, v in zip(lm.head, args, strict=True):
                if t[0] == "c":
                    ok = ok and t[1] == v
                elif bound[t[1]] < 0:
                    bound[t[1]] = v
                else:
                    ok = ok and bound[t[1]] == v
            if not ok:
                continue
            for b in g.join(lm.domains, local[li], rels, bound):
                g.clock.tick()
                pre_gf = lm.pre(b)
                if pre_gf is False or (lm.cons is not None and lm.cons(b)):
                    continue
                emit(li, b, pre_gf)
    return raw


def ground(
    domain: ast.Domain,
    problem: ast.Problem,
    *,
    deadline: float | None = None,
    max_methods: int = 2_000_000,
    bottom_up_limit: int = 100_000,
) -> GroundModel:
    """Ground ``problem`` over ``domain`` with reachability pruning.

    Methods are grounded bottom-up (from the action instances upwards); when that produces more
    than ``bottom_up_limit`` methods (a task with many parameters, only a few instances of which
    the initial network needs), top-down instead (from the initial network's tasks downwards).
    Raises :class:`GroundError` on input the planner cannot handle (or beyond ``max_methods``
    methods) and :class:`GroundTimeout` when ``deadline`` (a ``time.monotonic()`` value) passes.
    """
    t0 = time.monotonic()
    if problem.htn is None:
        raise GroundError("the problem has no :htn initial task network")
    g = _Grounder(domain, problem, deadline if deadline is not None else float("inf"))

    # ---- relaxed reachability of lifted actions
    lifted: list[_LiftedAction] = []
    for a in domain.actions:
        where = f"action {a.name}"
        var_keys = [key(p.name) for p in a.parameters]
        vindex = {k: i for i, k in enumerate(var_keys)}
        domains = [g.domain_of(p.type) for p in a.parameters]
        lits = [
            _Literal(key(at.predicate), g.compile_terms(at.args, vindex, where))
            for at in _positive_atoms(a.precondition)
        ]
        adds: list[tuple[str, tuple[CTerm, ...], list[ast.Parameter]]] = []
        for at, positive in _effect_atoms_with_forall(a.effect):
            atom, fparams = at
            if not positive:
                continue
            vi = dict(vindex)
            for p in fparams:
                vi[key(p.name)] = len(vi)
            adds.append((key(atom.predicate), g.compile_terms(atom.args, vi, where), fparams))
        lifted.append(_LiftedAction(a, var_keys, domains, lits, adds))

    facts: dict[str, _Relation] = {}
    for pred, rows in g.init_facts.items():
        rel = facts.setdefault(pred, _Relation())
        for row in sorted(rows):
            rel.add(row)
    bindings: list[set[tuple[int, ...]]] = [set() for _ in lifted]
    changed_preds: set[str] | None = None  # None: first round, join everything
    while True:
        new_preds: set[str] = set()
        for ai, la in enumerate(lifted):
            if changed_preds is not None and not any(
                lit.rel in changed_preds for lit in la.literals
            ):
                continue
            found = bindings[ai]
            for b in list(g.join(la.domains, la.literals, facts)):
                if b in found:
                    continue
                found.add(b)
                for pred, terms, fparams in la.adds:
                    fdoms = [g.domain_of(p.type) for p in fparams]
                    for extra in itertools.product(*fdoms):
                        full = b + extra
                        row = tuple(full[t[1]] if t[0] == "v" else t[1] for t in terms)
                        if facts.setdefault(pred, _Relation()).add(row):
                            new_preds.add(pred)
        if not new_preds:
            break
        changed_preds = new_preds
    t_reach = time.monotonic()
    g.clock.check()

    inst = _Instantiator(g, facts)

    # ---- ground actions: the relaxed-reachable bindings are the relations methods join
    # against; an action is instantiated (exact precondition, effects) only when a method uses it
    actions: list[GroundAction] = []
    action_index: dict[tuple[str, tuple[int, ...]], int] = {}
    task_rel: dict[str, _Relation] = {}
    lifted_by_key: dict[str, _LiftedAction] = {}
    for ai, la in enumerate(lifted):
        k = key(la.action.name)
        lifted_by_key[k] = la
        rel = task_rel.setdefault(k, _Relation())
        for b in sorted(bindings[ai]):
            rel.add(b)

    pre_fns: dict[str, Callable[[tuple[int, ...]], GF]] = {}
    for k, la in lifted_by_key.items():
        # positive static conjuncts were joined exactly: every binding satisfies them
        rest = [
            c
            for c in ast.conjuncts(la.action.precondition)
            if not (isinstance(c, ast.Atom) and key(c.predicate) not in g.fluent_preds)
        ]
        pre_fns[k] = inst.compile(
            ast.And(tuple(rest)),
            {vk: i for i, vk in enumerate(la.var_keys)},
            len(la.var_keys),
            f"action {la.action.name}",
        )

    def instantiate(k: str, b: tuple[int, ...]) -> int:
        """The index of ground action ``k(b)``; -1 when its precondition is statically false."""
        idx = action_index.get((k, b))
        if idx is not None:
            return idx
        g.clock.tick()
        la = lifted_by_key[k]
        a = la.action
        where = f"action {a.name}"
        pre = _masks(pre_fns[k](b))
        env = dict(zip(la.var_keys, b, strict=True))
        if pre is None:
            action_index[(k, b)] = -1
            return -1
        effs: list[tuple[GF, int, int]] = []
        inst.effect(a.effect, env, where, True, effs)
        add = delete = 0
        conds: list[tuple[int, int, tuple[GF, ...], int, int]] = []
        for c, ad, de in effs:
            if c is True:
                add |= ad
                delete |= de
            else:
                cm = _masks(c)
                if cm is not None:
                    conds.append((*cm, ad, de))
        idx = len(actions)
        action_index[(k, b)] = idx
        actions.append(
            GroundAction(a.name, tuple(g.obj_names[i] for i in b), *pre, add, delete, tuple(conds))
        )
        return idx

    t_actions = time.monotonic()
    g.clock.check()

    # ---- methods, bottom-up to a fixpoint over compound tasks
    top_method = ast.Method(
        name=TOP_NAME,
        parameters=problem.htn.parameters,
        task=TOP_NAME,
        task_args=(),
        network=problem.htn.network,
    )
    methods_src: list[ast.Method] = list(domain.methods)
    for m in methods_src:
        if key(m.task) not in g.tasks:
            raise GroundError(
                f"method {m.name} decomposes the undeclared task {m.task!r}", m.task_span or m.span
            )
    for st in (*problem.htn.network.subtasks, *(s for m in methods_src for s in m.subtasks)):
        k = key(st.task)
        if k not in g.tasks and k not in g.actions:
            raise GroundError(
                f"subtask ({st.task} ...) names neither a task nor an action", st.span
            )

    lms: list[_LM] = []
    all_methods = [*methods_src, top_method]
    total_order = True
    for m in all_methods:
        where = "the initial task network" if m is top_method else f"method {m.name}"
        var_keys = [key(p.name) for p in m.parameters]
        vindex = {k: i for i, k in enumerate(var_keys)}
        domains = [g.domain_of(p.type) for p in m.parameters]
        head: tuple[CTerm, ...] = ()
        if m is not top_method:
            t = g.tasks[key(m.task)]
            if len(m.task_args) != len(t.parameters):
                raise GroundError(
                    f"method {m.name}: task {t.name} takes {len(t.parameters)} arguments, "
                    f"got {len(m.task_args)}",
                    m.task_span or m.span,
                )
            # a head variable must also admit the task parameter's type
            head = g.compile_terms(m.task_args, vindex, where)
            for ct, tp in zip(head, t.parameters, strict=True):
                if ct[0] == "v":
                    allowed = set(g.domain_of(tp.type))
                    domains[ct[1]] = tuple(o for o in domains[ct[1]] if o in allowed)
        mlits: list[_Literal] = []
        sub_terms: list[tuple[str, tuple[CTerm, ...]]] = []
        compound: set[str] = set()
        for st in m.network.subtasks:
            k = key(st.task)
            decl = g.tasks.get(k) or g.actions.get(k)
            assert decl is not None
            if len(st.args) != len(decl.parameters):
                raise GroundError(
                    f"{where}: subtask {st.task} takes {len(decl.parameters)} arguments, "
                    f"got {len(st.args)}",
                    st.span,
                )
            terms = g.compile_terms(st.args, vindex, where)
            sub_terms.append((k, terms))
            # subtask relations live apart from predicates (a task may share a predicate's name)
            mlits.append(_Literal((_TASK_REL if k in g.tasks else _ACTION_REL) + k, terms))
            if k in g.tasks:
                compound.add(k)
        for patom in _positive_atoms(m.precondition):
            mlits.append(
                _Literal(key(patom.predicate), g.compile_terms(patom.args, vindex, where))
            )
        order, preds = _network_preds(m.network, where)
        sub_terms = [sub_terms[i] for i in order]
        total_order = total_order and preds is None
        # a variable used nowhere only needs its type to be non-empty: one witness suffices
        used = _formula_vars(m.precondition) | _formula_vars(m.network.constraints)
        used |= {key(t.name) for t in m.task_args if isinstance(t, ast.Var)}
        used |= {key(t.name) for st in m.network.subtasks for t in st.args if isinstance(t, ast.Var)}
        for idx, vk in enumerate(var_keys):
            if vk not in used and vindex[vk] == idx:
                domains[idx] = domains[idx][:1]
        # positive static conjuncts are joined exactly, so every binding satisfies them
        pre_rest = [
            c
            for c in ast.conjuncts(m.precondition)
            if not (isinstance(c, ast.Atom) and key(c.predicate) not in g.fluent_preds)
        ]
        pre_fn = inst.compile(
            ast.And(tuple(pre_rest)) if m.precondition is not None else None,
            vindex,
            len(var_keys),
            where,
        )
        cons_fn = inst.compile_constraints(m, vindex, where)
        lms.append(
            _LM(m, var_keys, domains, mlits, head, sub_terms, preds, compound, pre_fn, cons_fn)
        )

    rels: dict[str, _Relation] = dict(facts)
    rels.update({_ACTION_REL + k: rel for k, rel in task_rel.items()})
    for k in g.tasks:
        rels[_TASK_REL + k] = _Relation()
    # ground tasks by (key, args) -> index into tasks; tasks[0] is the top
    tasks: list[GroundTask] = [GroundTask(TOP_NAME, ())]
    task_index: dict[tuple[str, tuple[int, ...]], int] = {(TOP_NAME, ()): 0}
    top_li = len(lms) - 1
    mode = "bottom-up"
    try:
        raw_methods = _bottom_up(g, lms, rels, min(max_methods, bottom_up_limit))
    except _TooMany:
        mode = "top-down"
        raw_methods = _top_down(g, lms, rels, max_methods)
    t_methods = time.monotonic()
    g.clock.check()

    # ---- build ground methods with ids
    hidden_actions: list[GroundAction] = []

    def task_id(k: str, row: tuple[int, ...]) -> int:
        """Compound task ids are provisional here: offset later by the final action count."""
        idx = task_index.get((k, row))
        if idx is None:
            idx = len(tasks)
            task_index[(k, row)] = idx
            decl = g.tasks[k]
            tasks.append(GroundTask(decl.name, tuple(g.obj_names[i] for i in row)))
        return idx

    # provisional encoding: primitive -> ("a", index), compound -> ("t", index)
    prov: list[tuple[str, int, int, list[tuple[str, int]], tuple[frozenset[int], ...] | None, tuple[str, ...]]] = []
    for li, b, pre_gf in raw_methods:
        g.clock.tick()
        lm = lms[li]
        pre = _masks(pre_gf)
        if pre is None:
            continue
        subs: list[tuple[str, int]] = []
        applicable = True
        for k, terms in lm.sub_terms:
            row = tuple(b[t[1]] if t[0] == "v" else t[1] for t in terms)
            if k in g.actions:
                ai2 = instantiate(k, row)
                if ai2 < 0:  # an action subtask that is statically inapplicable
                    applicable = False
                    break
                subs.append(("a", ai2))
            else:
                subs.append(("t", task_id(k, row)))
        if not applicable:
            continue
        has_pre = lm.m.precondition is not None and pre != (0, 0, ())
        if has_pre:
            hidden_actions.append(
                GroundAction(
                    PREC_PREFIX + lm.m.name,
                    tuple(g.obj_names[i] for i in b),
                    *pre,
                    0,
                    0,
                    (),
                    True,
                )
            )
            subs.insert(0, ("h", len(hidden_actions) - 1))
        if li == top_li:
            tid = 0
        else:
            hrow = tuple(b[t[1]] if t[0] == "v" else t[1] for t in lm.head)
            tid = task_id(key(lm.m.task), hrow)
        preds = lm.preds
        if has_pre and preds is not None:
            # the precondition action comes before every other subtask
            preds = (frozenset(), *(frozenset({0} | {j + 1 for j in p}) for p in preds))
        prov.append(
            (lm.m.name, tid, len(prov), subs, preds, tuple(g.obj_names[i] for i in b))
        )

    n_act_base = len(actions)
    all_actions = actions + hidden_actions
    na = len(all_actions)

    def enc(s: tuple[str, int]) -> int:
        if s[0] == "a":
            return s[1]
        if s[0] == "h":
            return n_act_base + s[1]
        return na + s[1]

    methods: list[GroundMethod] = []
    for name, tid, _, subs, preds, margs in prov:
        methods.append(GroundMethod(name, na + tid, tuple(enc(s) for s in subs), preds, margs))

    model = GroundModel(
        actions=all_actions,
        tasks=tasks,
        methods=methods,
        facts=inst.fact_names,
        init=0,
        goal_pos=0,
        goal_neg=0,
        goal_extra=(),
        total_order=total_order,
    )
    init = 0
    for pred, rows in g.init_facts.items():
        for row in rows:
            bit = inst.fact_bit.get((pred, row))
            if bit is not None:
                init |= 1 << bit
    model.init = init
    model.structure = _structure(g, inst, domain)
    goal = _masks(inst.formula(problem.goal, {}, "the goal")) if problem.goal is not None else (0, 0, ())
    if goal is None:
        model.goal_possible = False
    else:
        model.goal_pos, model.goal_neg, model.goal_extra = goal
    model = _prune(model, g.clock)
    t_end = time.monotonic()
    model.stats.update(
        {
            "time_reachability": t_reach - t0,
            "time_actions": t_actions - t_reach,
            "time_methods": t_methods - t_actions,
            "time_prune": t_end - t_methods,
            "lifted_action_bindings": sum(len(b) for b in bindings),
            "raw_methods": len(raw_methods),
            "method_grounding": mode,
        }
    )
    return model


def _structure(g: _Grounder, inst: _Instantiator, domain: ast.Domain) -> Structure:
    constants = {g.obj_index[key(c.name)] for c in domain.constants}
    types_of: list[list[str]] = [[] for _ in g.obj_names]
    for t, members in sorted(g.type_members.items()):
        for i in members:
            types_of[i].append(t)
    sigs = [
        (0, i, ()) if i in constants else (1, -1, tuple(types_of[i]))
        for i in range(len(g.obj_names))
    ]
    rank = {sg: r for r, sg in enumerate(sorted(set(sigs)))}
    atoms: list[tuple[str, tuple[int, ...]]] = [("", ())] * len(inst.fact_names)
    for fact, bit in inst.fact_bit.items():
        atoms[bit] = fact
    static = sorted((p, row) for p, rows in inst.static.items() for row in rows)
    return Structure(
        tuple(g.obj_names),
        tuple(rank[sg] for sg in sigs),
        tuple(atoms),
        tuple(static),
        dict(g.obj_index),
    )


def _effect_atoms_with_forall(
    e: ast.Formula | None,
    positive: bool = True,
    params: tuple[ast.Parameter, ...] = (),
) -> Iterator[tuple[tuple[ast.Atom, list[ast.Parameter]], bool]]:
    if e is None:
        return
    if isinstance(e, ast.Atom):
        yield (e, list(params)), positive
    elif isinstance(e, ast.Not):
        yield from _effect_atoms_with_forall(e.arg, not positive, params)
    elif isinstance(e, ast.And):
        for a in e.args:
            yield from _effect_atoms_with_forall(a, positive, params)
    elif isinstance(e, ast.Forall):
        yield from _effect_atoms_with_forall(e.body, positive, params + e.parameters)
    elif isinstance(e, ast.When):
        yield from _effect_atoms_with_forall(e.effect, positive, params)


def _prune(model: GroundModel, clock: _Deadline | None = None) -> GroundModel:
    """Iterate relaxed action reachability, bottom-up removal of unrefinable tasks and
    top-down reachability from the top task to a fixpoint, then renumber everything densely."""
    na = len(model.actions)
    nt = len(model.tasks)
    nm = len(model.methods)
    alive_m = [True] * nm
    methods_of: list[list[int]] = [[] for _ in range(nt)]
    users: list[list[int]] = [[] for _ in range(na + nt)]
    for mi, m in enumerate(model.methods):
        methods_of[m.task - na].append(mi)
        for s in set(m.subtasks):
            users[s].append(mi)
    alive = [True] * (na + nt)  # unified task-id space: actions, then compound tasks
    pres = [a.pre_pos for a in model.actions]
    adds = []
    for a in model.actions:
        add = a.add
        for c in a.cond:
            add |= c[3]
        adds.append(add)

    def bottom_up() -> bool:
        """Least fixpoint: an action is refinable when alive, a method when all its subtasks
        are, a compound task when one of its methods is.  Kills the rest; True if any died."""
        ok = [False] * (na + nt)
        missing = [0] * nm
        todo: list[int] = []
        for i in range(na):
            if alive[i]:
                ok[i] = True
                todo.append(i)
        for mi, m in enumerate(model.methods):
            if alive_m[mi]:
                missing[mi] = len(set(m.subtasks))
                if missing[mi] == 0 and not ok[m.task]:
                    ok[m.task] = True
                    todo.append(m.task)
        while todo:
            x = todo.pop()
            for mi in users[x]:
                if alive_m[mi]:
                    missing[mi] -= 1
                    if missing[mi] == 0:
                        t = model.methods[mi].task
                        if not ok[t]:
                            ok[t] = True
                            todo.append(t)
        died = False
        for mi in range(nm):
            if alive_m[mi] and missing[mi] > 0:
                alive_m[mi] = False
                died = True
        for x in range(na, na + nt):
            if alive[x] and not ok[x]:
                alive[x] = False
                died = True
        return died

    while True:
        if clock is not None:
            clock.check()
        # relaxed reachability of the live actions from the initial state
        reached = model.init
        pending = [i for i in range(na) if alive[i] and adds[i]]
        grow = True
        while grow:
            grow = False
            rest: list[int] = []
            for i in pending:
                if reached & pres[i] == pres[i]:
                    if adds[i] & ~reached:
                        reached |= adds[i]
                        grow = True
                else:
                    rest.append(i)
            pending = rest
        # actions without add effects (method preconditions among them) only need checking once
        pending += [
            i for i in range(na) if alive[i] and not adds[i] and reached & pres[i] != pres[i]
        ]
        for i in pending:
            alive[i] = False
        died = bottom_up()
        # top-down from the top task
        seen = [False] * (na + nt)
        reach_m = [False] * nm
        if alive[na]:
            seen[na] = True
            todo = [na]
            while todo:
                t = todo.pop()
                for mi in methods_of[t - na]:
                    if not alive_m[mi]:
                        continue
                    reach_m[mi] = True
                    for s in model.methods[mi].subtasks:
                        if not seen[s]:
                            seen[s] = True
                            if s >= na:
                                todo.append(s)
        removed = False
        for x in range(na + nt):
            if alive[x] and not seen[x]:
                alive[x] = False
                removed = True
        for mi in range(nm):
            if alive_m[mi] and not reach_m[mi]:
                alive_m[mi] = False
        if not pending and not removed and not died:
            break
        if not any(alive[i] for i in range(na)) and not alive[na]:
            break
    alive_a = alive[:na]
    alive_t = alive[na:]
    # renumber
    amap: dict[int, int] = {}
    actions: list[GroundAction] = []
    for i in range(na):
        if alive_a[i]:
            amap[i] = len(actions)
            actions.append(model.actions[i])
    tmap: dict[int, int] = {}
    tasks: list[GroundTask] = []
    # the top task keeps index 0 even when it is dead (the problem is then unsolvable)
    for i in range(nt):
        if alive_t[i] or i == 0:
            tmap[i] = len(tasks)
            old = model.tasks[i]
            tasks.append(GroundTask(old.name, old.args))
    new_na = len(actions)

    def remap(s: int) -> int:
        return amap[s] if s < na else new_na + tmap[s - na]

    methods: list[GroundMethod] = []
    for mi, m in enumerate(model.methods):
        if not alive_m[mi]:
            continue
        gm = GroundMethod(
            m.name, remap(m.task), tuple(remap(s) for s in m.subtasks), m.preds, m.args
        )
        tasks[gm.task - new_na].methods.append(len(methods))
        methods.append(gm)
    model.actions = actions
    model.tasks = tasks
    model.methods = methods
    return model
