"""Hierarchy checks on the task decomposition graph.

Nodes are ``("task", k)``, ``("action", k)`` and ``("method", k)`` (``k`` a case-folded name);
edges go task -> method (decomposed by) and method -> subtask.  Checks: actions used by no method
(H601), tasks without methods (H602), tasks with no primitive refinement (H603, a fixpoint: a
task is refinable when one of its methods has only refinable subtasks -- so a method that
decomposes a task straight into an action, as in IPC Barman-BDI, is fine), tasks unreachable from
the root tasks (H604) or from the problem's initial network (H605), the root tasks (H606) and
recursion (H607).
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING, Any

from ..ast import Domain, Problem, key
from ..diagnostics import Related, Severity
from ..roots import root_tasks
from .context import Checker
from .graphs import Graph, descendants, strongly_connected_components

if TYPE_CHECKING:
    import networkx as nx

__all__ = ["check_hierarchy", "decomposition_graph"]

Node = tuple[str, str]


def decomposition_graph(domain: Domain) -> nx.DiGraph:
    """The task decomposition graph of `domain` (undefined subtasks are left out), as a
    ``networkx.DiGraph`` (imported here: the checks use :func:`decomposition`).

    >>> import hddl
    >>> d = hddl.parse_domain("(define (domain d) (:task t) (:action a)"
    ...     " (:method m :parameters () :task (t) :ordered-subtasks (and (a))))")
    >>> sorted(decomposition_graph(d).edges)
    [(('method', 'm'), ('action', 'a')), (('task', 't'), ('method', 'm'))]
    """
    import networkx as nx

    d = decomposition(domain)
    g: Any = nx.DiGraph()
    g.add_nodes_from(d.nodes)
    g.add_edges_from(d.edges)
    return g


def decomposition(domain: Domain) -> Graph[Node]:
    """The task decomposition graph of `domain`, as a :class:`~hddl.validation.graphs.Graph`."""
    g: Graph[Node] = Graph()
    tasks = {key(t.name) for t in domain.tasks}
    actions = {key(a.name) for a in domain.actions}
    for k in tasks:
        g.add_node(("task", k))
    for k in actions:
        g.add_node(("action", k))
    for m in domain.methods:
        mk = ("method", key(m.name))
        if mk in g:  # duplicate method name (H106): keep the first
            continue
        g.add_node(mk)
        head = key(m.task)
        if head in tasks:
            g.add_edge(("task", head), mk)
        for s in m.network.subtasks:
            sk = key(s.task)
            if sk in tasks:
                g.add_edge(mk, ("task", sk))
            elif sk in actions:
                g.add_edge(mk, ("action", sk))
    return g


def check_hierarchy(ck: Checker, domain: Domain, problem: Problem | None) -> None:
    if not (domain.tasks or domain.methods):
        return  # a classical (PDDL) domain: nothing hierarchical to check
    syms = ck.symbols
    g = decomposition(domain)
    htn_names = set()
    if problem is not None and problem.htn is not None:
        htn_names = {key(s.task) for s in problem.htn.network.subtasks}

    # H601: actions no method uses
    for k, a in syms.actions.items():
        node = ("action", k)
        if g.in_degree(node) == 0 and k not in htn_names:
            ck.emit(
                "H601",
                f"action '{a.name}' is used by no method, so no plan can contain it",
                ck.name_span(a),
                context=f"action {a.name}",
                severity=Severity.ERROR if ck.strict else None,
                hint=f"add a method whose subtasks include ({a.name}{''.join(' ' + p.name for p in a.parameters)}), or remove the action",
            )

    # H602: tasks without methods
    no_methods: set[str] = set()
    for k, t in syms.tasks.items():
        if g.out_degree(("task", k)) == 0:
            no_methods.add(k)
            ck.emit(
                "H602",
                f"task '{t.name}' has no method, so it can never be decomposed",
                ck.name_span(t),
                context=f"task {t.name}",
                hint=f"add (:method m-{t.name} :parameters (...) :task ({t.name} ...) :ordered-subtasks (...))",
            )

    # H603: refinability fixpoint (worklist over reverse edges, linear in the graph size)
    refinable = _refinable(g)
    for k, t in syms.tasks.items():
        node = ("task", k)
        if k in no_methods or node in refinable:
            continue
        blockers: list[str] = []
        related: list[Related] = []
        for mk in g.successors(node):
            stuck: list[str] = []
            for sub in g.successors(mk):
                if sub not in refinable:
                    name = _name(syms, sub)
                    stuck.append(name)
                    if name not in blockers:
                        blockers.append(name)
            m = syms.methods.get(mk[1])
            span = ck.name_span(m) if m is not None else None
            if span is not None and m is not None:
                related.append(Related(span, f"method {m.name} needs {', '.join(sorted(stuck))}"))
        ck.emit(
            "H603",
            f"task '{t.name}' can never be refined into primitive actions: every method needs a subtask "
            f"that cannot be ({', '.join(sorted(blockers))})",
            ck.name_span(t),
            context=f"task {t.name}",
            related=tuple(related),
            hint="give one method a decomposition that ends in actions (a base case)",
        )

    # roots and reachability
    roots = root_tasks(domain, "auto")
    if roots:
        marked = any(t.is_marked_root for t in domain.tasks)
        how = "marked" if marked else ("subtasks of no method" if len(roots) < len(domain.tasks) else "every task")
        ck.emit(
            "H606",
            f"root tasks ({how}): {', '.join(t.name for t in roots)}",
            None,
            context="hierarchy",
        )
        reach = _reachable(g, [("task", key(t.name)) for t in roots])
        for k, t in syms.tasks.items():
            if ("task", k) not in reach:
                root_spans = ((ck.name_span(r), r.name) for r in roots[:5])
                ck.emit(
                    "H604",
                    f"task '{t.name}' is not reachable from the root tasks ({', '.join(r.name for r in roots)})",
                    ck.name_span(t),
                    context=f"task {t.name}",
                    related=tuple(Related(sp, f"root task {n}") for sp, n in root_spans if sp is not None),
                    hint="use it as a subtask of a method, mark it as a root (; ROOT TASK), or remove it",
                )
    if problem is not None and problem.htn is not None:
        starts: list[Node] = []
        for k in htn_names:
            if k in syms.tasks:
                starts.append(("task", k))
        reach = _reachable(g, starts)
        for k, t in syms.tasks.items():
            if ("task", k) not in reach:
                ck.emit(
                    "H605",
                    f"task '{t.name}' is not reachable from the initial task network of problem '{problem.name}'",
                    ck.name_span(t),
                    context=f"task {t.name}",
                )

    # H607: recursion (strongly connected components over tasks)
    tg: Graph[str] = Graph()
    for u, v in g.edges:
        if u[0] == "method" and v[0] == "task":
            for parent in g.predecessors(u):
                tg.add_edge(parent[1], v[1])
    for comp in sorted((sorted(c) for c in strongly_connected_components(tg)), key=lambda c: c[0]):
        if len(comp) == 1 and not tg.has_edge(comp[0], comp[0]):
            continue
        names = [syms.tasks[k].name for k in comp]
        first = syms.tasks[comp[0]]
        ck.emit(
            "H607",
            ("task '" + names[0] + "' is recursive") if len(names) == 1 else f"tasks {', '.join(names)} are mutually recursive",
            ck.name_span(first),
            context=f"task {first.name}",
        )


def _name(syms: object, node: Node) -> str:
    kind, k = node
    table = getattr(syms, "tasks" if kind == "task" else "actions")
    decl = table.get(k)
    return decl.name if decl is not None else k


def _refinable(g: Graph[Node]) -> set[Node]:
    """Least fixpoint: actions; methods whose subtasks are all refinable; tasks with a
    refinable method."""
    missing: dict[Node, int] = {}
    done: set[Node] = set()
    queue: deque[Node] = deque()
    for n in g.nodes:
        if n[0] == "action":
            done.add(n)
            queue.append(n)
        elif n[0] == "method":
            c = g.out_degree(n)
            missing[n] = c
            if c == 0:
                done.add(n)
                queue.append(n)
    while queue:
        n = queue.popleft()
        for p in g.predecessors(n):
            if p in done:
                continue
            if p[0] == "task":
                done.add(p)
                queue.append(p)
            else:  # a method: one more subtask refinable
                missing[p] -= 1
                if missing[p] == 0:
                    done.add(p)
                    queue.append(p)
    return done


def _reachable(g: Graph[Node], starts: list[Node]) -> set[Node]:
    seen: set[Node] = set()
    for s in starts:
        if s in g and s not in seen:
            seen |= descendants(g, s)
    return seen


