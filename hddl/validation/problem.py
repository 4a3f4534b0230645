"""Problem checks: objects (duplicates, types), ``:htn`` tasks and arguments, ``:init`` and
``:goal`` facts against predicates, objects and types.

``:init`` of a big problem holds tens of thousands of facts, so it is checked on a fast path:
dictionary lookups with memoised keys and per-predicate sets of admissible types; diagnostic
objects are built only for facts that are wrong.
"""

from __future__ import annotations

from ..ast import NumericAssign, Problem, key
from .context import Checker, related
from .declarations import check_network
from .formulas import check_atom, check_formula, check_numeric
from .names import check_duplicate_params, check_duplicates
from .types import check_declared_types
from .variables import Frame

__all__ = ["check_problem"]


def check_problem(ck: Checker, problem: Problem) -> None:
    syms = ck.symbols
    ctx = f"problem {problem.name}"
    d = ck.domain
    if key(problem.domain) != key(d.name):
        ck.emit(
            "H701",
            f"problem '{problem.name}' is for domain '{problem.domain}', but the domain is '{d.name}'",
            problem.span,
            context=ctx,
            related=related(d.span, "domain declared here"),
        )
    check_duplicates(ck, problem.objects, "H109", "object", "objects")
    check_declared_types(ck, problem.objects, "object", f"{ctx} objects")
    for o in problem.objects:
        c = syms.constants.get(key(o.name))
        if c is not None:
            ck.emit(
                "H110",
                f"object '{o.name}' repeats domain constant '{c[0].name}'",
                o.span,
                context=f"{ctx} objects",
                related=related(c[0].span, "constant declared here"),
                hint="remove it from :objects; constants are available in every problem",
            )
    if problem.htn is not None:
        hctx = f"{ctx} :htn"
        params = problem.htn.parameters
        check_duplicate_params(ck, params, "parameter", hctx)
        check_declared_types(ck, params, "parameter", hctx)
        fr = Frame(ck.scope(params), hctx, syms.objects, "the :htn", in_problem=not params)
        check_network(ck, problem.htn.network, fr)
    elif problem.goal is None:
        ck.emit(
            "H702",
            f"problem '{problem.name}' has neither an initial task network (:htn) nor a :goal",
            problem.span,
            context=ctx,
        )
    _check_init(ck, problem, f"{ctx} :init")
    if problem.goal is not None:
        check_formula(ck, problem.goal, Frame({}, f"{ctx} :goal", syms.objects, "the goal", in_problem=True))
    if problem.constraints is not None:
        check_formula(ck, problem.constraints, Frame({}, f"{ctx} :constraints", syms.objects, "the constraints", in_problem=True))


def _check_init(ck: Checker, problem: Problem, ctx: str) -> None:
    syms = ck.symbols
    objects = syms.objects
    desc = syms.descendants
    # objects by raw spelling and by key, with their type keys
    by_name: dict[str, tuple[str, ...]] = {}
    for k, (decl, types) in objects.items():
        by_name[k] = types
        by_name[decl.name] = types
    # predicate spelling -> per argument the names of admissible objects (built on first use)
    admissible: dict[str, tuple[frozenset[str], ...] | None] = {}
    slow = Frame({}, ctx, objects, "the initial state", in_problem=True)

    groups: dict[tuple[str, ...], list[str]] = {}
    for name, types in by_name.items():
        groups.setdefault(types, []).append(name)
    everyone = frozenset(by_name)
    per_type: dict[tuple[str, ...], frozenset[str]] = {}

    def names_for(e: tuple[str, ...]) -> frozenset[str]:
        got = per_type.get(e)
        if got is None:
            if "object" in e:
                got = everyone
            else:
                ok = frozenset().union(*(desc.get(t, {t}) for t in e))
                got = frozenset(n for ts, ns in groups.items() if ok.issuperset(ts) for n in ns)
            per_type[e] = got
        return got

    def build(pred: str) -> tuple[frozenset[str], ...] | None:
        exp = syms.predicate_types.get(pred.casefold())
        return None if exp is None else tuple(names_for(e) for e in exp)

    for fact in problem.init:
        if isinstance(fact, NumericAssign):
            check_numeric(ck, fact.fluent, slow)
            check_numeric(ck, fact.value, slow)
            continue
        pred = fact.predicate
        try:
            sets = admissible[pred]
        except KeyError:
            sets = admissible[pred] = build(pred)
        args = fact.args
        if sets is not None and len(sets) == len(args):
            for a, names in zip(args, sets, strict=False):
                if a.name not in names:
                    break
            else:
                continue
        check_atom(ck, fact, slow)  # something is wrong: the slow path explains it
