"""Variables and constants: every ``?x`` must be declared by the enclosing declaration or a
quantifier, every name without ``?`` must be a constant (or, in a problem, an object); unused
parameters are reported as information."""

from __future__ import annotations

from dataclasses import field
from typing import TYPE_CHECKING

from ..ast import Parameter, Term, Var, key
from .context import Checker, Scope
from .symbols import suggest

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ..frozen import dataclass

__all__ = ["Frame", "check_unused", "term_types"]


@dataclass(slots=True)
class Frame:
    """What a term may refer to inside one declaration."""

    scope: Scope
    context: str
    #: constants (domain) or objects and constants (problem)
    consts: dict[str, tuple[Parameter, tuple[str, ...]]]
    #: declared parameters, named in messages
    owner: str = ""
    #: keys of variables used so far (for H303)
    used: set[str] = field(default_factory=set)
    #: names already reported in this declaration (one diagnostic per name)
    reported: set[str] = field(default_factory=set)
    in_problem: bool = False

    def child(self, params: tuple[Parameter, ...], ck: Checker) -> Frame:
        """The frame inside a quantifier over `params`."""
        scope = dict(self.scope)
        scope.update(ck.scope(params))
        return Frame(scope, self.context, self.consts, self.owner, self.used, self.reported, self.in_problem)


def term_types(ck: Checker, term: Term, frame: Frame) -> tuple[str, ...] | None:
    """The type keys a term admits, or None (after a diagnostic) when it is undeclared."""
    if isinstance(term, Var):
        k = term.name.casefold()
        entry = frame.scope.get(k)
        if entry is not None:
            frame.used.add(k)
            return entry[1]
        if k not in frame.reported:
            frame.reported.add(k)
            if frame.in_problem:
                ck.emit(
                    "H304",
                    f"variable '{term.name}' in the problem; only objects are allowed here",
                    term.span,
                    context=frame.context,
                    hint="declare it in the :htn's :parameters, or use an object name",
                )
            else:
                names = [p.name for p, _ in frame.scope.values()]
                declared = ", ".join(names) if names else "none"
                ck.emit(
                    "H301",
                    f"variable '{term.name}' is not declared (parameters of {frame.owner}: {declared})",
                    term.span,
                    context=frame.context,
                    hint=suggest(term.name, names) or f"add '{term.name} - TYPE' to the :parameters of {frame.owner}",
                )
        return None
    k = term.name.casefold()
    entry = frame.consts.get(k)
    if entry is not None:
        return entry[1]
    if k not in frame.reported:
        frame.reported.add(k)
        where = "an object or constant" if frame.in_problem else "a constant"
        hint = suggest(term.name, [p.name for p, _ in frame.consts.values()])
        if hint is None and not frame.in_problem:
            hint = f"declare it in (:constants {term.name} - TYPE), or write '?{term.name}' for a variable"
        ck.emit(
            "H118",
            f"'{term.name}' is not {where}",
            term.span,
            context=frame.context,
            hint=hint,
        )
    return None


def check_unused(ck: Checker, params: tuple[Parameter, ...], frame: Frame) -> None:
    """H303 (info) for parameters that the declaration never uses."""
    for p in params:
        if key(p.name) not in frame.used:
            ck.emit(
                "H303",
                f"parameter '{p.name}' of {frame.owner} is never used",
                p.span,
                context=frame.context,
            )

