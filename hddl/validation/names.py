"""Names: duplicate declarations (types, predicates, tasks, actions, methods, parameters,
constants), a task and an action sharing a name, undefined types in declarations, and cycles in
the type hierarchy."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..ast import Parameter, key, type_names
from .context import Checker, related
from .types import check_declared_types

__all__ = ["check_declarations", "check_duplicate_params", "check_duplicates"]


def check_duplicate_params(ck: Checker, params: tuple[Parameter, ...], what: str, context: str) -> None:
    """H107 for a variable declared twice in one parameter list."""
    if len(params) < 2:
        return
    seen: dict[str, Parameter] = {}
    for p in params:
        k = key(p.name)
        first = seen.get(k)
        if first is None:
            seen[k] = p
            continue
        ck.emit(
            "H107",
            f"{what} '{p.name}' is declared twice",
            p.span,
            context=context,
            related=related(first.span, "first declared here"),
            hint="rename one of them",
        )


def check_duplicates(
    ck: Checker, items: Sequence[Any], code: str, kind: str, context_of: str | None = None
) -> None:
    """One diagnostic per repeated name among `items` (nodes with ``name`` and ``span``)."""
    seen: dict[str, Any] = {}
    for it in items:
        k = key(it.name)
        first = seen.get(k)
        if first is None:
            seen[k] = it
            continue
        same = "" if first.name == it.name else f" (as '{first.name}'; names are case-insensitive)"
        ck.emit(
            code,
            f"{kind} '{it.name}' is declared twice{same}",
            ck.name_span(it),
            context=f"{context_of or kind} {it.name}",
            related=related(first.span, "first declared here"),
            hint=f"rename or remove one of the two {kind} declarations",
        )


def check_declarations(ck: Checker) -> None:
    d = ck.domain
    _check_types(ck)
    check_duplicates(ck, d.predicates, "H103", "predicate")
    check_duplicates(ck, d.tasks, "H104", "task")
    check_duplicates(ck, d.actions, "H105", "action")
    check_duplicates(ck, d.methods, "H106", "method")
    check_duplicates(ck, d.constants, "H108", "constant")
    check_declared_types(ck, d.constants, "constant", "constants")
    for p in d.predicates:
        ctx = f"predicate {p.name}"
        check_duplicate_params(ck, p.parameters, "parameter", ctx)
        check_declared_types(ck, p.parameters, "parameter", ctx, f"predicate '{p.name}'")
    for f in d.functions:
        ctx = f"function {f.name}"
        check_duplicate_params(ck, f.parameters, "parameter", ctx)
        check_declared_types(ck, f.parameters, "parameter", ctx, f"function '{f.name}'")
    actions = ck.symbols.actions
    for t in d.tasks:
        a = actions.get(key(t.name))
        if a is not None:
            ck.emit(
                "H112",
                f"task '{t.name}' has the name of primitive action '{a.name}'",
                ck.name_span(t),
                context=f"task {t.name}",
                related=related(a.span, "action declared here"),
                hint=f"rename the task, e.g. 't-{t.name}' (and the subtasks and method heads that mean it)",
            )


def _check_types(ck: Checker) -> None:
    syms = ck.symbols
    seen: dict[str, Any] = {}
    for t in ck.domain.types:
        k = key(t.name)
        first = seen.get(k)
        ctx = "types"
        if first is None:
            seen[k] = t
        else:
            fp = sorted(key(x) for x in type_names(first.parent))
            tp = sorted(key(x) for x in type_names(t.parent))
            if fp == tp:
                ck.emit(
                    "H101",
                    f"type '{t.name}' is declared twice",
                    t.span,
                    context=ctx,
                    related=related(first.span, "first declared here"),
                    hint="remove the second declaration",
                )
            else:
                parents = sorted(syms.type_spelling.get(p, p) for p in syms.parents.get(k, ()))
                ck.emit(
                    "H102",
                    f"type '{t.name}' is declared with several parents: {', '.join(parents)}",
                    t.span,
                    context=ctx,
                    related=related(first.span, "first declared here"),
                )
    for k in sorted(syms.cyclic):
        decl = syms.type_decls.get(k)
        if decl is None:
            continue
        ck.emit(
            "H119",
            f"type '{decl.name}' is part of a cycle in the type hierarchy",
            decl.span,
            context="types",
            hint="a type cannot be its own (indirect) parent; remove one of the parent links",
        )
