"""Type checks: declared types of parameters, constants and objects; argument types against
parameter types with subtype semantics (``either`` included).

Passing a variable of a supertype where a subtype is expected is common in IPC domains and PANDA
accepts it (grounding filters the instances), so it is a warning (H205); only arguments whose
type can never meet the expected one are errors (H204).
"""

from __future__ import annotations

from ..ast import Parameter, TypeRef, type_names
from ..source import Span
from .context import Checker, related
from .symbols import suggest

__all__ = ["check_argument", "check_declared_types"]


def check_declared_types(
    ck: Checker, params: tuple[Parameter, ...], what: str, context: str, owner: str | None = None
) -> None:
    """H113 for every parameter (constant, object) whose type is not declared."""
    for p in params:
        _check_typeref(ck, p.type, p.span, f"{what} '{p.name}'" + (f" of {owner}" if owner else ""), context)


def _check_typeref(ck: Checker, t: TypeRef, span: Span | None, what: str, context: str) -> None:
    if t is None:
        return
    syms = ck.symbols
    if isinstance(t, str) and t.casefold() in syms.parents:
        return
    for name in type_names(t):
        if not syms.has_type(name):
            ck.emit(
                "H113",
                f"{what} has type '{name}', which is not declared in :types",
                getattr(t, "span", None) or span,
                context=context,
                hint=suggest(name, syms.type_spelling.values()) or _declare_hint(ck, name),
            )


def _declare_hint(ck: Checker, name: str) -> str:
    if not ck.symbols.typed:
        return f"add (:types {name}) to the domain"
    return f"declare it in :types, e.g. '{name} - object'"


def check_argument(
    ck: Checker,
    actual: tuple[str, ...],
    expected: tuple[str, ...],
    span: Span | None,
    what: str,
    target: str,
    decl_span: Span | None,
    context: str,
) -> None:
    """Compare the type of one argument with the parameter type it is passed to.

    `what` names the argument ("argument 2 '?x'"), `target` the callee ("of predicate 'on'").
    """
    rel = ck.symbols.relation(actual, expected)
    if rel == 0:
        return
    syms = ck.symbols
    a, e = syms.type_text(actual), syms.type_text(expected)
    if rel == 2:
        ck.emit(
            "H204",
            f"{what} {target} has type '{a}', but '{e}' is expected (the types have no object in common)",
            span,
            context=context,
            related=related(decl_span, "parameter declared here"),
        )
    else:
        ck.emit(
            "H205",
            f"{what} {target} has type '{a}', more general than the expected '{e}'",
            span,
            context=context,
            related=related(decl_span, "parameter declared here"),
            hint=f"declare it with type '{e}' if only such objects are meant",
        )
