"""The few directed-graph algorithms the validator needs, over plain dicts.

Why not networkx: importing it takes longer (0.15-0.4 s) than all of ``hddl check`` on a 10 KB
domain may take, and the validator needs only a first cycle, reachability and strongly
connected components.  :mod:`hddl.view` still draws with networkx
(:func:`hddl.validation.hierarchy.decomposition_graph` builds a ``networkx.DiGraph``).

Iteration follows insertion order (nodes, then each node's out-edges), as networkx's does, so
:func:`find_cycle` reports the cycle ``networkx.find_cycle`` reports.

>>> g = Graph()
>>> for u, v in [("a", "b"), ("b", "c"), ("c", "b"), ("c", "d")]:
...     g.add_edge(u, v)
>>> find_cycle(g)
[('b', 'c'), ('c', 'b')]
>>> sorted(descendants(g, "b")), [sorted(c) for c in strongly_connected_components(g)]
(['b', 'c', 'd'], [['d'], ['b', 'c'], ['a']])
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Iterator
from itertools import pairwise
from typing import Generic, TypeVar

__all__ = ["Graph", "descendants", "find_cycle", "strongly_connected_components"]

N = TypeVar("N", bound=Hashable)


class Graph(Generic[N]):
    """A directed graph without parallel edges: ordered successor and predecessor sets."""

    __slots__ = ("pred", "succ")

    def __init__(self) -> None:
        self.succ: dict[N, dict[N, None]] = {}
        self.pred: dict[N, dict[N, None]] = {}

    def add_node(self, n: N) -> None:
        if n not in self.succ:
            self.succ[n] = {}
            self.pred[n] = {}

    def add_edge(self, u: N, v: N) -> None:
        self.add_node(u)
        self.add_node(v)
        self.succ[u][v] = None
        self.pred[v][u] = None

    def __contains__(self, n: object) -> bool:
        return n in self.succ

    @property
    def nodes(self) -> Iterable[N]:
        return self.succ.keys()

    @property
    def edges(self) -> Iterator[tuple[N, N]]:
        return ((u, v) for u, vs in self.succ.items() for v in vs)

    def successors(self, n: N) -> Iterable[N]:
        return self.succ[n].keys()

    def predecessors(self, n: N) -> Iterable[N]:
        return self.pred[n].keys()

    def has_edge(self, u: N, v: N) -> bool:
        return v in self.succ.get(u, ())

    def in_degree(self, n: N) -> int:
        return len(self.pred[n])

    def out_degree(self, n: N) -> int:
        return len(self.succ[n])


def find_cycle(g: Graph[N]) -> list[tuple[N, N]] | None:
    """The edges of the first cycle a depth-first search meets (from the nodes in insertion
    order), starting at the node it closes on; ``None`` when the graph is acyclic."""
    done: set[N] = set()
    for start in g.nodes:
        if start in done:
            continue
        path: list[N] = [start]
        on_path: dict[N, int] = {start: 0}  # node -> its index in path
        stack = [iter(g.successors(start))]
        while stack:
            head = path[-1]
            for v in stack[-1]:
                if v in on_path:
                    cycle = path[on_path[v]:]
                    return [*pairwise(cycle), (head, v)]
                if v not in done:
                    on_path[v] = len(path)
                    path.append(v)
                    stack.append(iter(g.successors(v)))
                    break
            else:
                stack.pop()
                done.add(path.pop())
                del on_path[head]
    return None


def descendants(g: Graph[N], start: N) -> set[N]:
    """`start` and every node reachable from it."""
    seen = {start}
    todo = [start]
    while todo:
        for v in g.successors(todo.pop()):
            if v not in seen:
                seen.add(v)
                todo.append(v)
    return seen


def strongly_connected_components(g: Graph[N]) -> list[set[N]]:
    """The strongly connected components (Tarjan's algorithm, iterative: no recursion limit on
    deep hierarchies)."""
    index: dict[N, int] = {}
    low: dict[N, int] = {}
    on_stack: set[N] = set()
    stack: list[N] = []
    out: list[set[N]] = []
    for root in g.nodes:
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(g.successors(root)))]
        while work:
            n, it = work[-1]
            for v in it:
                if v not in index:
                    index[v] = low[v] = len(index)
                    stack.append(v)
                    on_stack.add(v)
                    work.append((v, iter(g.successors(v))))
                    break
                if v in on_stack:
                    low[n] = min(low[n], index[v])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[n])
                if low[n] == index[n]:
                    comp: set[N] = set()
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        comp.add(m)
                        if m == n:
                            break
                    out.append(comp)
    return out
