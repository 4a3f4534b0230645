"""Pass 1, reachability: each action's positive preconditions joined against the facts
reachable in the delete relaxation, iterated to a fixpoint (an action is re-joined only when one
of its precondition predicates gained facts)."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

from ... import ast
from ...ast import key
from .core import CTerm, _Grounder, _Literal, _Relation
from .formulas import _effect_atoms_with_forall, _positive_atoms

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ...frozen import dataclass


@dataclass(slots=True)
class _LiftedAction:
    action: ast.Action
    var_keys: list[str]
    domains: list[tuple[int, ...]]
    literals: list[_Literal]
    adds: list[tuple[str, tuple[CTerm, ...], list[ast.Parameter]]]




def lift_actions(g: _Grounder, domain: ast.Domain) -> list[_LiftedAction]:
    """Each action compiled for the join: parameter domains, positive precondition literals,
    add effects (with the parameters of enclosing ``forall``)."""
    lifted: list[_LiftedAction] = []
    for a in domain.actions:
        g.limits.step()
        where = f"action {a.name}"
        var_keys = [key(p.name) for p in a.parameters]
        vindex = {k: i for i, k in enumerate(var_keys)}
        domains = [g.domain_of(p.type) for p in a.parameters]
        lits = [
            _Literal(key(at.predicate), g.compile_terms(at.args, vindex, where))
            for at in _positive_atoms(a.precondition)
        ]
        adds: list[tuple[str, tuple[CTerm, ...], list[ast.Parameter]]] = []
        for at, positive in _effect_atoms_with_forall(a.effect):
            atom, fparams = at
            if not positive:
                continue
            vi = dict(vindex)
            for p in fparams:
                vi[key(p.name)] = len(vi)
            adds.append((key(atom.predicate), g.compile_terms(atom.args, vi, where), fparams))
        lifted.append(_LiftedAction(a, var_keys, domains, lits, adds))
    return lifted


def reachable(
    g: _Grounder, lifted: list[_LiftedAction]
) -> tuple[dict[str, _Relation], list[set[tuple[int, ...]]]]:
    """The facts reachable in the delete relaxation, and each action's reachable bindings."""
    limits = g.limits
    facts: dict[str, _Relation] = {}
    for pred, rows in g.init_facts.items():
        rel = facts.setdefault(pred, _Relation())
        for row in sorted(rows):
            limits.step()
            rel.add(row)
    bindings: list[set[tuple[int, ...]]] = [set() for _ in lifted]
    changed_preds: set[str] | None = None  # None: first round, join everything
    while True:
        new_preds: set[str] = set()
        for ai, la in enumerate(lifted):
            limits.step()
            if changed_preds is not None and not any(
                lit.rel in changed_preds for lit in la.literals
            ):
                continue
            found = bindings[ai]
            for b in list(g.join(la.domains, la.literals, facts)):
                if b in found:
                    continue
                found.add(b)
                for pred, terms, fparams in la.adds:
                    fdoms = [g.domain_of(p.type) for p in fparams]
                    for extra in itertools.product(*fdoms):
                        limits.step()
                        full = b + extra
                        row = tuple(full[t[1]] if t[0] == "v" else t[1] for t in terms)
                        if facts.setdefault(pred, _Relation()).add(row):
                            new_preds.add(pred)
        if not new_preds:
            break
        changed_preds = new_preds
    return facts, bindings
