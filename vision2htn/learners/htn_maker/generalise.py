"""Generalisation: merging lifted methods instead of piling them up.

A method ``G`` *covers* a method ``S`` of the same task when every refinement ``S`` allows is
one ``G`` allows too, so ``S`` can go:

- **subsumption** (HTN-Maker's own): the same subtasks, and a mapping of ``G``'s variables onto
  ``S``'s terms under which ``G``'s precondition is part of ``S``'s.  The mapping need not be
  one-to-one, so this also merges methods that differ only in **object roles** — a method
  learned where one cook did everything is covered by the one learned where two cooks shared
  the work (HDDL variables may co-designate), which is the generalisation across agents;
- **optional subtasks**: ``G`` has extra compound subtasks whose annotated effects ``S``'s
  precondition already guarantees (``go-to ?a ?l`` before a pick-up where ``S`` requires
  ``(at ?a ?l)``): each is refined by its task's base method, so ``G`` does what ``S`` does;
- **independent reordering**: ``S``'s subtasks are a permutation of ``G``'s, and the steps the
  permutation swaps did not interact in ``S``'s demonstration (neither needs or changes what
  the other changes).

>>> from hddl.ast import Method, TaskNetwork, Subtask, Var, Atom, And, Parameter
>>> def m(pre, subs):
...     return Learned.make(Method("m", (), "t", (Var("?x"),), TaskNetwork(subs, ordered=True), pre))
>>> g = m(Atom("p", (Var("?x"),)), (Subtask("a", (Var("?x"),)),))
>>> s = m(And((Atom("p", (Var("?x"),)), Atom("q", (Var("?x"),)))), (Subtask("a", (Var("?x"),)),))
>>> covers(g, s), covers(s, g)
(True, False)
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hddl.ast import (
    And,
    Atom,
    Method,
    Not,
    Parameter,
    Subtask,
    Task,
    TaskNetwork,
    Var,
    conjuncts,
    key,
)

from .extraction import Candidate
from .lifting import normalise_pre
from .traces import Literal, conjunct_literals

__all__ = ["Learned", "covers", "merge", "tail_recursive"]

#: at most this many alignments of a method's subtasks onto another's are tried
_MAX_ALIGNMENTS = 64


@dataclass
class Learned:
    """A lifted method with what the merging needs: its normalised precondition, its subtask
    names, a demonstrated segment it came from (for independence), and its support."""

    method: Method
    pre: frozenset[Literal]
    task: str
    steps: tuple[str, ...]
    ground: Candidate | None = None
    #: how many demonstrated segments this method explains (itself and the ones it covers)
    support: int = 1
    #: the demonstrated segments it explains ("trace, steps i-j")
    sources: list[str] = field(default_factory=list)
    #: made by :func:`tail_recursive` (declared before the method it was made from)
    tail: bool = False
    #: the ground candidate segments this method explains (its own and the ones it absorbed):
    #: what :mod:`.explanation` builds the demonstrations' own decompositions from
    grounds: list[Candidate] = field(default_factory=list)

    @classmethod
    def make(cls, method: Method, ground: Candidate | None = None) -> Learned:
        src = [f"{ground.trace}, steps {ground.start + 1}-{ground.end}"] if ground is not None else []
        return cls(
            method,
            normalise_pre(method),
            key(method.task),
            tuple(key(s.task) for s in method.network.subtasks),
            ground,
            1,
            src,
            grounds=[ground] if ground is not None else [],
        )

    def absorb(self, other: Learned) -> None:
        self.support += other.support
        self.sources.extend(s for s in other.sources if s not in self.sources)
        self.grounds.extend(other.grounds)


def _is_var(term: str) -> bool:
    return term.startswith("?")


def _terms(m: Method, order: Sequence[int] | None = None) -> list[list[str]]:
    subs = m.network.subtasks
    idx = range(len(subs)) if order is None else order
    return [[key(t.name) for t in m.task_args]] + [[key(t.name) for t in subs[i].args] for i in idx]


def _bind(sigma: dict[str, str], g: str, s: str) -> bool:
    if not _is_var(g):
        return g == s
    return sigma.setdefault(g, s) == s


def _match(todo: Sequence[Literal], spec: frozenset[Literal], sigma: dict[str, str]) -> bool:
    """Extend ``sigma`` so that every literal of ``todo`` maps into ``spec`` (backtracking)."""
    by_pred: dict[tuple[bool, str, int], list[tuple[str, ...]]] = {}
    for pos, pred, args in spec:
        by_pred.setdefault((pos, pred, len(args)), []).append(args)
    # the most constrained literals first: fewest candidates
    items = sorted(todo, key=lambda lit: len(by_pred.get((lit[0], lit[1], len(lit[2])), ())))

    def go(i: int, sg: dict[str, str]) -> bool:
        if i == len(items):
            return True
        pos, pred, args = items[i]
        for cand in by_pred.get((pos, pred, len(args)), ()):
            nxt = dict(sg)
            if all(_bind(nxt, x, y) for x, y in zip(args, cand, strict=True)) and go(i + 1, nxt):
                return True
        return False

    return go(0, sigma)


def _embeddings(general: Sequence[str], specific: Sequence[str]) -> Iterator[tuple[int, ...]]:
    """Increasing positions of ``general`` at which ``specific``'s subtask names occur in order."""
    count = 0

    def go(i: int, start: int, acc: list[int]) -> Iterator[tuple[int, ...]]:
        nonlocal count
        if count >= _MAX_ALIGNMENTS:
            return
        if i == len(specific):
            count += 1
            yield tuple(acc)
            return
        for k in range(start, len(general) - (len(specific) - i) + 1):
            if general[k] == specific[i]:
                yield from go(i + 1, k + 1, [*acc, k])

    yield from go(0, 0, [])


def _permutations(general: Sequence[str], specific: Sequence[str]) -> Iterator[tuple[int, ...]]:
    """Orders ``perm`` with ``general[perm[i]] == specific[i]`` other than the identity."""
    if sorted(general) != sorted(specific):
        return
    slots: dict[str, list[int]] = {}
    for k, name in enumerate(general):
        slots.setdefault(name, []).append(k)
    choices = [slots[name] for name in specific]
    for n, perm in enumerate(itertools.product(*choices)):
        if n >= _MAX_ALIGNMENTS:
            return
        if len(set(perm)) == len(perm) and list(perm) != sorted(perm):
            yield tuple(perm)


def _effect_literals(task: Task, args: Sequence[str]) -> frozenset[Literal]:
    b = {key(p.name): a for p, a in zip(task.parameters, args, strict=True)}
    return conjunct_literals(task.effect, b, strict=False) or frozenset()


def _aligned(general: Learned, specific: Learned, pos: Sequence[int], optional: Mapping[str, Task]) -> bool:
    """``general`` covers ``specific`` when specific's subtask ``i`` is general's ``pos[i]`` and
    every other subtask of general is optional (an annotated task whose effect specific's
    precondition guarantees)."""
    g_terms = _terms(general.method)
    s_terms = _terms(specific.method)
    sigma: dict[str, str] = {}
    if len(g_terms[0]) != len(s_terms[0]):
        return False
    for x, y in zip(g_terms[0], s_terms[0], strict=True):
        if not _bind(sigma, x, y):
            return False
    for i, k in enumerate(pos):
        gs, ss = g_terms[k + 1], s_terms[i + 1]
        if len(gs) != len(ss) or not all(_bind(sigma, x, y) for x, y in zip(gs, ss, strict=True)):
            return False
    todo = list(general.pre)
    used = set(pos)
    for k, name in enumerate(general.steps):
        if k in used:
            continue
        task = optional.get(name)
        if task is None or len(task.parameters) != len(g_terms[k + 1]):
            return False
        todo.extend(_effect_literals(task, g_terms[k + 1]))
    return _match(todo, specific.pre, sigma)


def _independent(a: Candidate | None, i: int, j: int) -> bool:
    """Steps ``i`` and ``j`` of a demonstrated segment neither need nor change what the other
    changes (atoms compared regardless of sign)."""
    if a is None:
        return False
    si, sj = a.steps[i], a.steps[j]
    ci = {(p, x) for _, p, x in si.changes}
    cj = {(p, x) for _, p, x in sj.changes}
    ni = {(p, x) for _, p, x in si.needs}
    nj = {(p, x) for _, p, x in sj.needs}
    return not (ci & (cj | nj) or cj & ni)


def covers(
    general: Learned,
    specific: Learned,
    optional: Mapping[str, Task] | None = None,
    *,
    reorder: bool = True,
) -> bool:
    """Whether ``general`` allows every refinement ``specific`` allows (see the module doc).

    ``optional``: the tasks (by case-folded name) that have a base method, so that an extra
    subtask of ``general`` is refined to nothing where its effect already holds.
    """
    if general is specific or general.task != specific.task:
        return False
    opt = optional or {}
    if general.steps == specific.steps and _aligned(general, specific, range(len(specific.steps)), opt):
        return True
    if len(general.steps) > len(specific.steps) and opt:
        for pos in _embeddings(general.steps, specific.steps):
            if _aligned(general, specific, pos, opt):
                return True
    if reorder and len(general.steps) == len(specific.steps):
        for perm in _permutations(general.steps, specific.steps):
            # specific's step i sits at general's perm[i]: every pair whose order flips must
            # have been independent where specific was demonstrated
            flips = [
                (i, j)
                for i in range(len(perm))
                for j in range(i + 1, len(perm))
                if perm[i] > perm[j]
            ]
            if all(_independent(specific.ground, i, j) for i, j in flips) and _aligned(
                general, specific, perm, {}
            ):
                return True
    return False


def merge(
    items: Sequence[Learned], optional: Mapping[str, Task] | None = None, *, reorder: bool = True
) -> list[Learned]:
    """The items no other item covers, each having absorbed the support of those it covers.

    Items are taken in order; a newcomer covered by a kept item is absorbed by it, and one that
    covers kept items replaces them.  Deterministic for a given order.
    """
    kept: dict[str, list[Learned]] = {}
    for item in items:
        pool = kept.setdefault(item.task, [])
        host = next((old for old in pool if covers(old, item, optional, reorder=reorder)), None)
        if host is not None:
            host.absorb(item)
            continue
        beaten = [old for old in pool if covers(item, old, optional, reorder=reorder)]
        for old in beaten:
            item.absorb(old)
        pool[:] = [old for old in pool if old not in beaten]
        pool.append(item)
    return [it for pool in kept.values() for it in pool]


def tail_recursive(item: Learned, tasks: Mapping[str, Task]) -> Learned | None:
    """The tail-recursive twin of a left-recursive step method, or None.

    Goal regression learns ``t(x) -> [t(y), step(y, x)]`` (reach a neighbour ``y`` of the goal,
    then step onto it): read forwards, it is ``t(x) -> [step(y, z), t(x)]`` where ``t(y)`` holds
    now (take one step from where the task's effect holds, then go on).  Both refine to the same
    walks; a depth-first planner follows the second forwards from the current state and stops
    at the goal, whereas it expands the first backwards from the goal into long detours.  The
    twin's precondition is the original's with the head's changed arguments renamed to fresh
    variables, plus the inner task's effect.

    >>> from hddl.ast import Method, TaskNetwork, Subtask, Var, Atom, Parameter, Task
    >>> go = Task("go", (Parameter("?a"), Parameter("?l")), effect=Atom("at", (Var("?a"), Var("?l"))))
    >>> left = Learned.make(Method("m", (Parameter("?a"), Parameter("?l"), Parameter("?x")), "go",
    ...     (Var("?a"), Var("?l")), TaskNetwork((Subtask("go", (Var("?a"), Var("?x"))),
    ...     Subtask("move", (Var("?a"), Var("?x"), Var("?l")))), ordered=True),
    ...     Atom("conn", (Var("?x"), Var("?l")))))
    >>> twin = tail_recursive(left, {"go": go})
    >>> [str(s) for s in twin.method.network.subtasks]
    ['(t1 (move ?a ?x ?l-next))', '(t2 (go ?a ?l))']
    >>> sorted(twin.pre)
    [(True, 'at', ('?a', '?x')), (True, 'conn', ('?x', '?l-next'))]
    """
    m = item.method
    subs = m.network.subtasks
    task = tasks.get(item.task)
    if task is None or len(subs) != 2 or key(subs[0].task) != item.task or key(subs[1].task) in tasks:
        return None
    head = [key(t.name) for t in m.task_args]
    inner = [key(t.name) for t in subs[0].args]
    if len(head) != len(inner) or not all(_is_var(x) for x in head + inner):
        return None
    changed = {h for h, i in zip(head, inner, strict=True) if h != i}
    if not changed:
        return None
    taken = {key(p.name) for p in m.parameters}
    rename: dict[str, str] = {}
    params = list(m.parameters)
    types = {key(p.name): p.type for p in m.parameters}
    for t in m.task_args:
        if key(t.name) in changed and key(t.name) not in rename:
            fresh = f"{t.name}-next"
            while key(fresh) in taken:
                fresh += "-2"
            taken.add(key(fresh))
            rename[key(t.name)] = fresh
            params.append(Parameter(fresh, types.get(key(t.name))))

    def term(t: Any) -> Any:
        return Var(rename[key(t.name)]) if isinstance(t, Var) and key(t.name) in rename else t

    def formula(f: Any) -> Any:
        if isinstance(f, Atom):
            return Atom(f.predicate, tuple(term(t) for t in f.args))
        if isinstance(f, Not):
            return Not(formula(f.arg))
        return f

    step = Subtask(subs[1].task, tuple(term(t) for t in subs[1].args), "t1")
    again = Subtask(subs[0].task, m.task_args, "t2")
    b = {key(p.name): t for p, t in zip(task.parameters, subs[0].args, strict=True)}
    here = [
        Atom(c.predicate, tuple(b.get(key(t.name), t) if isinstance(t, Var) else t for t in c.args))
        for c in conjuncts(task.effect)
        if isinstance(c, Atom)
    ]
    pre = [formula(c) for c in conjuncts(m.precondition)] + here
    twin = Method(
        m.name,
        tuple(params),
        m.task,
        m.task_args,
        TaskNetwork((step, again), ordered=True),
        And(tuple(pre)) if pre else None,
        comments=(f"tail-recursive twin of: {m.comments[0]}" if m.comments else "tail-recursive twin",),
    )
    out = Learned.make(twin)  # no demonstrated segment of its own: never reordered
    out.support = item.support
    out.sources = list(item.sources)
    out.tail = True
    return out
