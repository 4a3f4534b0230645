"""Objects, types and relations of one grounding run, and the join every pass is built on.

The join binds a conjunction of relational literals against hash-indexed relations; its order
is chosen greedily (most bound positions, then the smallest relation) with a heap, in time
``O((literals + terms) log literals)``, and it runs on an explicit stack, so a method with
thousands of subtasks neither recurses nor spends quadratic time choosing.
"""

from __future__ import annotations

import heapq
import itertools
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

from ... import ast
from ...ast import key
from ..limits import Limits
from .formulas import _effect_atoms
from .model import GroundError

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ...frozen import dataclass

# a term compiled against a variable list: ("v", index) or ("c", object index)
CTerm = tuple[str, int]


class JoinOverflow(Exception):
    """A join produced more rows than its ``max_rows``."""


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


class _Grounder:
    def __init__(self, domain: ast.Domain, problem: ast.Problem, limits: Limits) -> None:
        self.domain = domain
        self.problem = problem
        self.limits = limits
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

    def _emit(
        self,
        binding: list[int],
        free: list[int],
        free_domains: list[tuple[int, ...]],
        out: list[tuple[int, ...]],
        max_rows: int,
    ) -> None:
        """A complete binding of the joined variables, times every value of the free ones."""
        if not free:
            out.append(tuple(binding))
            if len(out) > max_rows:
                raise JoinOverflow
            return
        step = self.limits.step
        for combo in itertools.product(*free_domains):
            step()
            for k, v in zip(free, combo, strict=True):
                binding[k] = v
            out.append(tuple(binding))
            if len(out) > max_rows:
                raise JoinOverflow
        for k in free:
            binding[k] = -1

    def join(
        self,
        domains: Sequence[tuple[int, ...]],
        literals: Sequence[_Literal],
        relations: dict[str, _Relation],
        bound: Sequence[int] | None = None,
        max_rows: int | None = None,
        max_visits: int | None = None,
    ) -> list[tuple[int, ...]]:
        """All bindings of the variables (``domains[i]`` the objects variable ``i`` may take)
        under which every literal's tuple is in its relation.  ``bound`` pre-binds variables
        (-1 = free).  Raises :class:`JoinOverflow` as soon as there are more than
        ``max_rows`` bindings (the result is a list: a cross product of billions must stop
        before it is built, not after), or once it has looked at more than ``max_visits`` rows
        of its relations (partial bindings that a later literal rejects cost as much)."""
        cap = max_rows if max_rows is not None else sys.maxsize
        visits = max_visits if max_visits is not None else sys.maxsize
        n = len(domains)
        binding = list(bound) if bound is not None else [-1] * n
        dom_sets = [frozenset(d) for d in domains]
        for i, v in enumerate(binding):
            if v >= 0 and v not in dom_sets[i]:
                return []
        order = _join_order(literals, relations, [v >= 0 for v in binding], self.limits)
        is_bound = [v >= 0 for v in binding]
        for lit, _, _ in order:
            for t in lit.terms:
                if t[0] == "v":
                    is_bound[t[1]] = True
        free = [i for i in range(n) if not is_bound[i]]
        empty = _Relation()
        step = self.limits.step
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

        if not steps:
            self._emit(binding, free, free_domains, out, cap)
            return out
        # depth-first over the steps on an explicit stack of row iterators (a method with
        # thousands of subtasks joins thousands of literals)
        stack: list[Iterator[tuple[int, ...]]] = []

        def rows(depth: int) -> Iterator[tuple[int, ...]]:
            _, positions, sources, _, _ = steps[depth]
            values = tuple(t[1] if t[0] == "c" else binding[t[1]] for t in sources)
            return iter(steps[depth][0].lookup(positions, values))

        stack.append(rows(0))
        while stack:
            depth = len(stack) - 1
            row = next(stack[-1], None)
            if row is None:
                stack.pop()
                continue
            step()
            visits -= 1
            if visits < 0:
                raise JoinOverflow
            _, _, _, binds, repeats = steps[depth]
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
            if not ok:
                continue
            if depth + 1 == last:
                self._emit(binding, free, free_domains, out, cap)
            else:
                stack.append(rows(depth + 1))
        del rows
        return out




#: joins of up to this many literals choose their order by rescanning (quadratic, but cheaper
#: than a heap at this size)
SMALL_JOIN = 24


def _join_order_small(
    literals: Sequence[_Literal], relations: dict[str, _Relation], is_bound: list[bool]
) -> list[tuple[_Literal, tuple[int, ...], tuple[CTerm, ...]]]:
    order: list[tuple[_Literal, tuple[int, ...], tuple[CTerm, ...]]] = []
    sizes = {lit.rel: len(relations[lit.rel]) if lit.rel in relations else 0 for lit in literals}
    remaining = list(literals)
    while remaining:
        best = min(
            remaining,
            key=lambda lit: (
                -sum(1 for t in lit.terms if t[0] == "c" or is_bound[t[1]]),
                sizes[lit.rel],
            ),
        )
        remaining.remove(best)
        positions = tuple(i for i, t in enumerate(best.terms) if t[0] == "c" or is_bound[t[1]])
        order.append((best, positions, best.terms))
        for t in best.terms:
            if t[0] == "v":
                is_bound[t[1]] = True
    return order


def _join_order(
    literals: Sequence[_Literal],
    relations: dict[str, _Relation],
    is_bound: list[bool],
    limits: Limits,
) -> list[tuple[_Literal, tuple[int, ...], tuple[CTerm, ...]]]:
    """The greedy static join order: most bound positions first, then the smallest relation,
    then source order.  A heap keyed by those, with an entry pushed again whenever a literal
    gains a bound position (stale entries are skipped), keeps it ``O((L + T) log L)``; a
    few literals are ordered by plain rescans, which cost less there."""
    if len(literals) <= SMALL_JOIN:
        return _join_order_small(literals, relations, is_bound)
    n_bound: list[int] = []
    users: dict[int, list[int]] = {}
    sizes: list[int] = []
    for li, lit in enumerate(literals):
        c = 0
        for t in lit.terms:
            if t[0] == "c" or is_bound[t[1]]:
                c += 1
            else:
                users.setdefault(t[1], []).append(li)
        n_bound.append(c)
        rel = relations.get(lit.rel)
        sizes.append(len(rel) if rel is not None else 0)
    heap = [(-n_bound[li], sizes[li], li) for li in range(len(literals))]
    heapq.heapify(heap)
    done = [False] * len(literals)
    order: list[tuple[_Literal, tuple[int, ...], tuple[CTerm, ...]]] = []
    while heap:
        limits.step()
        neg, _, li = heapq.heappop(heap)
        if done[li] or -neg != n_bound[li]:
            continue
        done[li] = True
        best = literals[li]
        positions = tuple(i for i, t in enumerate(best.terms) if t[0] == "c" or is_bound[t[1]])
        order.append((best, positions, best.terms))
        for t in best.terms:
            if t[0] == "v" and not is_bound[t[1]]:
                is_bound[t[1]] = True
                for other in users.pop(t[1], ()):
                    if not done[other]:
                        n_bound[other] += 1
                        heapq.heappush(heap, (-n_bound[other], sizes[other], other))
    return order
