"""One walk over a formula or effect: predicates defined (H114), predicate arity (H201),
argument types (H204/H205), variables and constants (H301/H118), quantifier parameters (H107,
H113), functions (H120/H206); the language features met are recorded for the requirement check.
"""

from __future__ import annotations

from ..ast import (
    And,
    Atom,
    BinaryOp,
    Comparison,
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
    When,
    key,
)
from .context import Checker, related
from .names import check_duplicate_params
from .symbols import suggest
from .types import check_argument, check_declared_types
from .variables import Frame, term_types

__all__ = ["check_atom", "check_formula", "check_numeric"]


def check_formula(ck: Checker, f: Formula | None, frame: Frame, *, effect: bool = False) -> None:
    """Check a precondition, goal, constraint (``effect=False``) or an effect (``effect=True``)."""
    if f is None:
        return
    # explicit stack instead of recursion: generated formulas can nest deeply
    stack: list[tuple[Formula, Frame, bool]] = [(f, frame, effect)]
    ctx = frame.context
    while stack:
        node, fr, eff = stack.pop()
        if isinstance(node, Atom):
            check_atom(ck, node, fr)
        elif isinstance(node, And):
            for a in reversed(node.args):
                stack.append((a, fr, eff))
        elif isinstance(node, Not):
            if not eff and not isinstance(node.arg, Equals):
                ck.use("negative-preconditions", node.span, ctx)
            stack.append((node.arg, fr, eff))
        elif isinstance(node, Equals):
            ck.use("equality", node.span, ctx)
            for t in (node.left, node.right):
                term_types(ck, t, fr)
        elif isinstance(node, Or | Imply):
            ck.use("disjunctive-preconditions", node.span, ctx)
            parts = node.args if isinstance(node, Or) else (node.antecedent, node.consequent)
            for a in reversed(parts):
                stack.append((a, fr, eff))
        elif isinstance(node, Exists | Forall):
            if eff:
                ck.use("conditional-effects", node.span, ctx)
            elif isinstance(node, Exists):
                ck.use("existential-preconditions", node.span, ctx)
            else:
                ck.use("universal-preconditions", node.span, ctx)
            check_duplicate_params(ck, node.parameters, "quantified variable", ctx)
            check_declared_types(ck, node.parameters, "quantified variable", ctx)
            stack.append((node.body, fr.child(node.parameters, ck), eff))
        elif isinstance(node, When):
            ck.use("conditional-effects", node.span, ctx)
            stack.append((node.effect, fr, True))
            stack.append((node.condition, fr, False))
        elif isinstance(node, Comparison):
            ck.use("numeric-fluents", node.span, ctx)
            check_numeric(ck, node.left, fr)
            check_numeric(ck, node.right, fr)
        elif isinstance(node, Increase):
            ck.use("action-costs" if key(node.fluent.name) == "total-cost" else "numeric-fluents", node.span, ctx)
            check_numeric(ck, node.fluent, fr)
            check_numeric(ck, node.amount, fr)


def check_atom(ck: Checker, atom: Atom, frame: Frame) -> None:
    """Predicate defined, arity and argument types of one atom."""
    syms = ck.symbols
    k = key(atom.predicate)
    pred = syms.predicates.get(k)
    if pred is None and k == "sortof" and len(atom.args) == 2 and "sortof" not in syms.predicates:
        # PANDA's type constraint in method :constraints: (sortof ?x - type)
        term_types(ck, atom.args[0], frame)
        tname = atom.args[1].name
        if not syms.has_type(tname):
            ck.emit(
                "H113",
                f"sortof constraint names type '{tname}', which is not declared in :types",
                atom.args[1].span or atom.span,
                context=frame.context,
                hint=suggest(tname, syms.type_spelling.values()),
            )
        return
    if pred is None:
        for t in atom.args:
            term_types(ck, t, frame)
        if "\0pred " + k in frame.reported:
            return
        frame.reported.add("\0pred " + k)
        ck.emit(
            "H114",
            f"predicate '{atom.predicate}' is not declared",
            atom.span,
            context=frame.context,
            hint=suggest(atom.predicate, [p.name for p in syms.predicates.values()])
            or f"declare it in :predicates, e.g. ({atom.predicate}{''.join(' ?x' + str(i + 1) for i in range(len(atom.args)))})",
        )
        return
    expected = syms.predicate_types[k]
    if len(atom.args) != len(expected):
        for t in atom.args:
            term_types(ck, t, frame)
        sig = " ".join(f"{p.name}" + (f" - {syms.type_text(syms.type_keys(p.type))}" if p.type else "") for p in pred.parameters)
        ck.emit(
            "H201",
            f"predicate '{pred.name}' takes {len(expected)} argument{'s' if len(expected) != 1 else ''}, "
            f"but {len(atom.args)} {'are' if len(atom.args) != 1 else 'is'} given",
            atom.span,
            context=frame.context,
            related=related(pred.span, f"declared here: ({pred.name}{' ' + sig if sig else ''})"),
        )
        return
    for i, (t, exp) in enumerate(zip(atom.args, expected, strict=False)):
        actual = term_types(ck, t, frame)
        if actual is None or exp == ("object",):
            continue
        check_argument(
            ck,
            actual,
            exp,
            t.span or atom.span,
            f"argument {i + 1} '{t.name}'",
            f"of predicate '{pred.name}'",
            pred.parameters[i].span,
            frame.context,
        )


def check_numeric(ck: Checker, e: NumericExpr, frame: Frame) -> None:
    """Functions in a numeric expression: declared (H120) and arity (H206)."""
    stack: list[NumericExpr] = [e]
    while stack:
        x = stack.pop()
        if isinstance(x, Number):
            continue
        if isinstance(x, BinaryOp):
            stack.append(x.right)
            stack.append(x.left)
            continue
        if isinstance(x, FunctionTerm):
            _function(ck, x, frame)


def _function(ck: Checker, f: FunctionTerm, frame: Frame) -> None:
    syms = ck.symbols
    decl = syms.functions.get(key(f.name))
    for t in f.args:
        term_types(ck, t, frame)
    if decl is None:
        if "\0fun " + key(f.name) in frame.reported:
            return
        frame.reported.add("\0fun " + key(f.name))
        ck.emit(
            "H120",
            f"function '{f.name}' is not declared",
            f.span,
            context=frame.context,
            hint=suggest(f.name, [x.name for x in syms.functions.values()])
            or f"declare it in (:functions ({f.name}) - number)",
        )
    elif len(decl.parameters) != len(f.args):
        ck.emit(
            "H206",
            f"function '{decl.name}' takes {len(decl.parameters)} argument(s), but {len(f.args)} are given",
            f.span,
            context=frame.context,
            related=related(decl.span, "declared here"),
        )
