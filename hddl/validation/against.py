"""Comparison of a (generated) HDDL domain against the PDDL domain it was built from:
primitive actions dropped (H801), added (H802), with changed parameters (H803) or changed
precondition/effect (H804); predicates redefined, dropped or added (H805-H807); types
redefined, dropped or added (H808-H810).

Actions are compared up to renaming of their parameters (by position) and the order of
conjuncts; names compare case-insensitively.
"""

from __future__ import annotations

from typing import Any

from ..ast import (
    Action,
    And,
    Atom,
    BinaryOp,
    Comparison,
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
    NumericExpr,
    Or,
    Parameter,
    Term,
    Var,
    When,
    conjuncts,
    key,
)
from ..writer import format_formula
from .context import Checker, related
from .symbols import Symbols

__all__ = ["check_against"]


def check_against(ck: Checker, pddl: Domain) -> None:
    mine, theirs = ck.symbols, Symbols.of(pddl)
    _types(ck, mine, theirs, pddl)
    _predicates(ck, mine, theirs, pddl)
    _actions(ck, mine, theirs, pddl)


def _sig(syms: Symbols, params: tuple[Parameter, ...]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(sorted(syms.type_keys(p.type))) for p in params)


def _params_text(params: tuple[Parameter, ...]) -> str:
    return "(" + " ".join(repr(p) for p in params) + ")"


def _types(ck: Checker, mine: Symbols, theirs: Symbols, pddl: Domain) -> None:
    for k in sorted(theirs.parents):
        if k == "object":
            continue
        name = theirs.type_spelling.get(k, k)
        decl = theirs.type_decls.get(k)
        if k not in mine.parents:
            ck.emit(
                "H809",
                f"type '{name}' of the PDDL domain is missing",
                ck.domain.span,
                context="types",
                related=related(decl.span if decl else None, "declared in the PDDL domain here"),
                hint="declare it in :types as in the PDDL domain",
            )
            continue
        # compare the closures: re-parenting that keeps every ancestor is no change
        a, b = mine.ancestors.get(k, frozenset()) - {k}, theirs.ancestors.get(k, frozenset()) - {k}
        if a != b:
            mdecl = mine.type_decls.get(k)
            ck.emit(
                "H808",
                f"type '{name}' has ancestors {_spell(a, mine)} here, but {_spell(b, theirs)} in the PDDL domain",
                mdecl.span if mdecl else ck.domain.span,
                context="types",
                related=related(decl.span if decl else None, "declared in the PDDL domain here"),
                hint="keep the PDDL domain's type hierarchy unchanged",
            )
    for k in sorted(mine.parents):
        if k != "object" and k not in theirs.parents:
            mdecl = mine.type_decls.get(k)
            ck.emit(
                "H810",
                f"type '{mine.type_spelling.get(k, k)}' is not in the PDDL domain",
                mdecl.span if mdecl else ck.domain.span,
                context="types",
            )


def _spell(keys: frozenset[str], syms: Symbols) -> str:
    return ", ".join(sorted(syms.type_spelling.get(p, p) for p in keys))


def _predicates(ck: Checker, mine: Symbols, theirs: Symbols, pddl: Domain) -> None:
    for k, p in theirs.predicates.items():
        q = mine.predicates.get(k)
        if q is None:
            ck.emit(
                "H806",
                f"predicate '{p.name}' of the PDDL domain is missing",
                ck.domain.span,
                context="predicates",
                related=related(p.span, "declared in the PDDL domain here"),
            )
        elif _sig(mine, q.parameters) != _sig(theirs, p.parameters):
            ck.emit(
                "H805",
                f"predicate '{q.name}' is declared as ({q.name} {' '.join(map(repr, q.parameters))}) here, "
                f"but as ({p.name} {' '.join(map(repr, p.parameters))}) in the PDDL domain",
                ck.name_span(q),
                context="predicates",
                related=related(p.span, "declared in the PDDL domain here"),
                hint="keep the predicates of the PDDL domain unchanged",
            )
    for k, q in mine.predicates.items():
        if k not in theirs.predicates:
            ck.emit("H807", f"predicate '{q.name}' is not in the PDDL domain", ck.name_span(q), context="predicates")


def _actions(ck: Checker, mine: Symbols, theirs: Symbols, pddl: Domain) -> None:
    for k, a in theirs.actions.items():
        b = mine.actions.get(k)
        if b is None:
            ck.emit(
                "H801",
                f"action '{a.name}' of the PDDL domain is missing",
                ck.domain.span,
                context=f"action {a.name}",
                related=related(a.span, "declared in the PDDL domain here"),
                hint="copy the action from the PDDL domain unchanged",
            )
            continue
        ctx = f"action {b.name}"
        if _sig(mine, b.parameters) != _sig(theirs, a.parameters):
            ck.emit(
                "H803",
                f"action '{b.name}' has parameters {_params_text(b.parameters)} here, "
                f"but {_params_text(a.parameters)} in the PDDL domain",
                ck.name_span(b),
                context=ctx,
                related=related(a.span, "declared in the PDDL domain here"),
                hint="copy the action from the PDDL domain unchanged",
            )
            continue
        for part in ("precondition", "effect"):
            diff = _diff(getattr(b, part), b, getattr(a, part), a)
            if diff:
                ck.emit(
                    "H804",
                    f"the {part} of action '{b.name}' differs from the PDDL domain: {diff}",
                    (getattr(b, part).span if getattr(b, part) is not None else None) or b.span,
                    context=ctx,
                    related=related(a.span, "declared in the PDDL domain here"),
                    hint="copy the action from the PDDL domain unchanged",
                )
    for k, b in mine.actions.items():
        if k not in theirs.actions:
            ck.emit(
                "H802",
                f"action '{b.name}' is not in the PDDL domain; plans using it cannot be executed there",
                ck.name_span(b),
                context=f"action {b.name}",
                hint="use only the PDDL domain's actions as primitive subtasks; model new steps as compound tasks",
            )


def _diff(f_mine: Formula | None, a_mine: Action, f_theirs: Formula | None, a_theirs: Action) -> str:
    env_m = {key(p.name): i for i, p in enumerate(a_mine.parameters)}
    env_t = {key(p.name): i for i, p in enumerate(a_theirs.parameters)}
    mine = {_norm(c, env_m): c for c in conjuncts(f_mine)}
    theirs = {_norm(c, env_t): c for c in conjuncts(f_theirs)}
    missing = [format_formula(theirs[n]) for n in theirs if n not in mine]
    extra = [format_formula(mine[n]) for n in mine if n not in theirs]
    parts = []
    if missing:
        parts.append("missing " + ", ".join(missing))
    if extra:
        parts.append(("added " if not missing else "and added ") + ", ".join(extra))
    return " ".join(parts)


def _term(t: Term, env: dict[str, Any]) -> Any:
    if isinstance(t, Var):
        k = key(t.name)
        return ("v", env.get(k, k))
    return ("c", key(t.name))


def _num(e: NumericExpr, env: dict[str, Any]) -> Any:
    if isinstance(e, Number):
        return ("n", e.value)
    if isinstance(e, FunctionTerm):
        return ("f", key(e.name), tuple(_term(t, env) for t in e.args))
    if isinstance(e, BinaryOp):
        return ("op", e.op, _num(e.left, env), _num(e.right, env))
    return ("?", repr(e))


def _norm(f: Formula, env: dict[str, Any]) -> Any:
    """A hashable normal form: conjunctions and disjunctions as sets, parameters by position."""
    if isinstance(f, Atom):
        return ("atom", key(f.predicate), tuple(_term(t, env) for t in f.args))
    if isinstance(f, Not):
        return ("not", _norm(f.arg, env))
    if isinstance(f, And):
        parts = frozenset(_norm(c, env) for c in conjuncts(f))
        return next(iter(parts)) if len(parts) == 1 else ("and", parts)
    if isinstance(f, Or):
        return ("or", frozenset(_norm(c, env) for c in f.args))
    if isinstance(f, Equals):
        return ("=", frozenset((_term(f.left, env), _term(f.right, env))))
    if isinstance(f, Imply):
        return ("imply", _norm(f.antecedent, env), _norm(f.consequent, env))
    if isinstance(f, Exists | Forall):
        inner = dict(env)
        depth = sum(1 for v in env.values() if isinstance(v, tuple))
        for i, p in enumerate(f.parameters):
            inner[key(p.name)] = ("q", depth + i)
        kind = "exists" if isinstance(f, Exists) else "forall"
        return (kind, tuple(key(str(p.type)) for p in f.parameters), _norm(f.body, inner))
    if isinstance(f, When):
        return ("when", _norm(f.condition, env), _norm(f.effect, env))
    if isinstance(f, Comparison):
        return ("cmp", f.op, _num(f.left, env), _num(f.right, env))
    if isinstance(f, Increase):
        return ("inc", f.op, _num(f.fluent, env), _num(f.amount, env))
    return ("?", repr(f))
