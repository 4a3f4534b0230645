"""Task-network orderings: unknown ids (H401), cycles (H402), ``:ordering`` without ids (H403),
duplicate subtask ids (H111)."""

from __future__ import annotations

from ..ast import TaskNetwork, key
from ..source import Span
from .context import Checker, related
from .graphs import Graph, find_cycle
from .symbols import suggest

__all__ = ["check_network_ids"]


def check_network_ids(ck: Checker, net: TaskNetwork, context: str) -> None:
    ids: dict[str, object] = {}
    for s in net.subtasks:
        if s.id is None:
            continue
        k = key(s.id)
        first = ids.get(k)
        if first is not None:
            ck.emit(
                "H111",
                f"subtask id '{s.id}' is used twice in this task network",
                s.span,
                context=context,
                related=related(getattr(first, "span", None), "first used here"),
                hint="give every subtask its own id",
            )
        else:
            ids[k] = s
    if not net.ordering:
        return
    if not ids:
        ck.emit(
            "H403",
            "the task network has :ordering constraints, but its subtasks have no ids",
            net.ordering[0].span or net.span,
            context=context,
            hint="write subtasks as (id (task args...)), e.g. (t1 (move ?a ?b)), and order the ids",
        )
        return
    graph: Graph[str] = Graph()
    spans: dict[tuple[str, str], Span | None] = {}
    names = [getattr(s, "id", "") for s in ids.values()]
    for o in net.ordering:
        ok = True
        for end in (o.before, o.after):
            if key(end) not in ids:
                ok = False
                ck.emit(
                    "H401",
                    f"ordering names subtask id '{end}', which this task network does not have "
                    f"(ids: {', '.join(n for n in names if n)})",
                    o.span,
                    context=context,
                    hint=suggest(end, [n for n in names if n]),
                )
        if ok:
            graph.add_edge(key(o.before), key(o.after))
            spans[key(o.before), key(o.after)] = o.span
    cycle = find_cycle(graph)
    if cycle is None:
        return
    first_span = spans[cycle[0]]
    spelled = {key(getattr(s, "id", "")): getattr(s, "id", "") for s in ids.values()}
    path = " < ".join([spelled.get(u, u) for u, _ in cycle] + [spelled.get(cycle[0][0], cycle[0][0])])
    ck.emit(
        "H402",
        f"the ordering constraints form a cycle: {path}",
        first_span or net.span,
        context=context,
        hint="remove one of the constraints on the cycle",
    )
