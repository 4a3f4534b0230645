"""Symbol tables, built once per validation run: types (a DAG with ancestor and descendant
closures), predicates, functions, tasks, actions, methods, constants and objects.

All tables are keyed by :func:`hddl.ast.key` (case-folded names).  The first declaration of a
name wins; duplicates are reported by :mod:`hddl.validation.names`.

>>> from hddl.ast import Domain, TypeDecl
>>> s = Symbols.of(Domain("d", types=(TypeDecl("truck", "vehicle"), TypeDecl("vehicle"))))
>>> s.is_subtype("truck", "object"), s.is_subtype("vehicle", "truck")
(True, False)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import field
from typing import TYPE_CHECKING

from ..ast import (
    Action,
    Domain,
    FunctionDecl,
    Method,
    Parameter,
    Predicate,
    Problem,
    Task,
    TypeDecl,
    TypeRef,
    key,
    type_names,
)
from ..source import Span

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["OBJECT", "Symbols", "suggest"]

OBJECT = "object"


def suggest(name: str, candidates: Iterable[str]) -> str | None:
    """A "did you mean" hint for an unknown `name`, or None when nothing is close.

    >>> suggest("stak", ["stack", "unstack", "pickup"])
    "did you mean 'stack' or 'unstack'?"
    """
    cands = sorted(set(candidates))
    by_key: dict[str, str] = {}
    for c in cands:
        by_key.setdefault(key(c), c)
    import difflib  # only where a name is unknown

    close = difflib.get_close_matches(key(name), list(by_key), n=3, cutoff=0.6)
    if not close:
        return None
    names = [f"'{by_key[c]}'" for c in close]
    return "did you mean " + (" or ".join(names) if len(names) <= 2 else ", ".join(names[:-1]) + " or " + names[-1]) + "?"


@dataclass(slots=True)
class Symbols:
    """The declarations of a domain (and optionally a problem), indexed for fast lookups."""

    domain: Domain
    #: type key -> set of direct parent keys (``object`` has none)
    parents: dict[str, set[str]] = field(default_factory=dict)
    #: type key -> its first declaration (types only named as parents are implicit: absent here)
    type_decls: dict[str, TypeDecl] = field(default_factory=dict)
    #: type key -> the type and all its ancestors (always including ``object``)
    ancestors: dict[str, frozenset[str]] = field(default_factory=dict)
    #: type key -> the type and all its descendants
    descendants: dict[str, frozenset[str]] = field(default_factory=dict)
    #: type keys on a cycle of the hierarchy
    cyclic: set[str] = field(default_factory=set)
    #: type key -> spelling of the first occurrence
    type_spelling: dict[str, str] = field(default_factory=dict)
    predicates: dict[str, Predicate] = field(default_factory=dict)
    functions: dict[str, FunctionDecl] = field(default_factory=dict)
    tasks: dict[str, Task] = field(default_factory=dict)
    actions: dict[str, Action] = field(default_factory=dict)
    methods: dict[str, Method] = field(default_factory=dict)
    #: constant key -> (declaration, admitted type keys)
    constants: dict[str, tuple[Parameter, tuple[str, ...]]] = field(default_factory=dict)
    #: object key -> (declaration, admitted type keys); constants included once a problem is added
    objects: dict[str, tuple[Parameter, tuple[str, ...]]] = field(default_factory=dict)
    #: whether the domain declares :types at all (untyped domains: everything is ``object``)
    typed: bool = False
    #: parameter type keys of predicates, tasks, actions and functions
    predicate_types: dict[str, tuple[tuple[str, ...], ...]] = field(default_factory=dict)
    task_types: dict[str, tuple[tuple[str, ...], ...]] = field(default_factory=dict)
    action_types: dict[str, tuple[tuple[str, ...], ...]] = field(default_factory=dict)
    _relations: dict[tuple[tuple[str, ...], tuple[str, ...]], int] = field(default_factory=dict)

    @classmethod
    def of(cls, domain: Domain, problem: Problem | None = None) -> Symbols:
        s = cls(domain)
        s._build_types(domain.types)
        for p in domain.predicates:
            s.predicates.setdefault(key(p.name), p)
        for f in domain.functions:
            s.functions.setdefault(key(f.name), f)
        for t in domain.tasks:
            s.tasks.setdefault(key(t.name), t)
        for a in domain.actions:
            s.actions.setdefault(key(a.name), a)
        for m in domain.methods:
            s.methods.setdefault(key(m.name), m)
        for c in domain.constants:
            s.constants.setdefault(key(c.name), (c, s.type_keys(c.type)))
        tk = s.type_keys
        s.predicate_types = {k: tuple(tk(x.type) for x in p.parameters) for k, p in s.predicates.items()}
        s.task_types = {k: tuple(tk(x.type) for x in t.parameters) for k, t in s.tasks.items()}
        s.action_types = {k: tuple(tk(x.type) for x in a.parameters) for k, a in s.actions.items()}
        s.objects = dict(s.constants)
        if problem is not None:
            s.add_problem(problem)
        return s

    def add_problem(self, problem: Problem) -> None:
        """Index the problem's objects; constants keep precedence (a repeat is H110)."""
        objects = dict(self.constants)
        for o in problem.objects:
            objects.setdefault(key(o.name), (o, self.type_keys(o.type)))
        self.objects = objects

    # -- types ---------------------------------------------------------------------------

    def _build_types(self, decls: tuple[TypeDecl, ...]) -> None:
        parents: dict[str, set[str]] = {OBJECT: set()}
        spelling: dict[str, str] = {OBJECT: OBJECT}
        for d in decls:
            k = key(d.name)
            spelling.setdefault(k, d.name)
            self.type_decls.setdefault(k, d)
            ps = parents.setdefault(k, set())
            for p in type_names(d.parent):
                pk = key(p)
                spelling.setdefault(pk, p)
                parents.setdefault(pk, set())
                if pk != k or d.parent is not None:
                    ps.add(pk)
        # every type but object sits below object
        for k, ps in parents.items():
            if k != OBJECT and not ps:
                ps.add(OBJECT)
        self.parents = parents
        self.type_spelling = spelling
        self.typed = bool(decls)
        self._close()

    def _close(self) -> None:
        """Ancestor and descendant closures; types on cycles are recorded, not looped over."""
        anc: dict[str, frozenset[str]] = {}
        state: dict[str, int] = {}  # 1 visiting, 2 done

        def visit(t: str) -> frozenset[str]:
            # iterative DFS: hierarchies can be deep in generated input
            stack: list[tuple[str, list[str]]] = [(t, sorted(self.parents.get(t, ())))]
            state[t] = 1
            while stack:
                node, todo = stack[-1]
                if todo:
                    p = todo.pop()
                    st = state.get(p)
                    if st == 1:
                        # a back edge: every type on the stack from p on is cyclic
                        names = [n for n, _ in stack]
                        self.cyclic.update(names[names.index(p) :])
                    elif st is None:
                        state[p] = 1
                        stack.append((p, sorted(self.parents.get(p, ()))))
                    continue
                stack.pop()
                out = {node}
                for p in self.parents.get(node, ()):
                    out |= anc.get(p, frozenset({p}))
                out.add(OBJECT)
                anc[node] = frozenset(out)
                state[node] = 2
            return anc[t]

        for t in sorted(self.parents):
            if t not in anc:
                visit(t)
        self.ancestors = anc
        desc: dict[str, set[str]] = {t: set() for t in anc}
        for t, ancs in anc.items():
            for a in ancs:
                desc.setdefault(a, set()).add(t)
        self.descendants = {t: frozenset(d) for t, d in desc.items()}

    def has_type(self, name: str) -> bool:
        return key(name) in self.parents

    def type_keys(self, t: TypeRef) -> tuple[str, ...]:
        """The case-folded type names a type reference admits."""
        if t is None:
            return (OBJECT,)
        if isinstance(t, str):
            return (key(t),)
        return tuple(key(x) for x in t.types)

    def is_subtype(self, sub: str, sup: str) -> bool:
        """Whether type `sub` is `sup` or below it (unknown types: only themselves and object)."""
        s, p = key(sub), key(sup)
        return p == OBJECT or s == p or p in self.ancestors.get(s, ())

    def relation(self, actual: tuple[str, ...], expected: tuple[str, ...]) -> int:
        """How type keys `actual` (a union) relate to `expected` (a union).

        0: every actual type is a subtype of an expected one (fits);
        1: some actual type is a supertype of, or overlaps with, an expected one (may fit);
        2: no object can have both (never fits).  Unknown types are treated as fitting, since
        they are reported separately.
        """
        cached = self._relations.get((actual, expected))
        if cached is not None:
            return cached
        rel = self._relation(actual, expected)
        self._relations[(actual, expected)] = rel
        return rel

    def _relation(self, actual: tuple[str, ...], expected: tuple[str, ...]) -> int:
        anc = self.ancestors
        fits = True
        for a in actual:
            aa = anc.get(a)
            if aa is None:
                continue
            if not any(e == OBJECT or e in aa for e in expected):
                fits = False
                break
        if fits:
            return 0
        desc = self.descendants
        for a in actual:
            da = desc.get(a)
            if da is None:
                return 1
            for e in expected:
                de = desc.get(e)
                if de is None or not da.isdisjoint(de):
                    return 1
        return 2

    def type_text(self, keys: tuple[str, ...]) -> str:
        names = [self.type_spelling.get(k, k) for k in keys]
        return names[0] if len(names) == 1 else f"(either {' '.join(names)})"

    # -- misc ----------------------------------------------------------------------------

    def declared_span(self, kind: str, name: str) -> Span | None:
        table: dict[str, object] = {
            "predicate": self.predicates,
            "task": self.tasks,
            "action": self.actions,
            "method": self.methods,
            "function": self.functions,
        }.get(kind, {})  # type: ignore[assignment]
        node = table.get(key(name))
        return getattr(node, "span", None)
