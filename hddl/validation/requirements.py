"""Requirements: unknown flags (H501) and features used without their requirement (H502).

Both are warnings: PANDA and most planners accept a domain whose requirements are incomplete.
"""

from __future__ import annotations

from ..ast import Domain, Parameter, Problem, key
from .context import Checker
from .symbols import suggest

__all__ = ["KNOWN_REQUIREMENTS", "check_requirements"]

#: PDDL 1.2 - 3.1 flags and the HDDL ones
KNOWN_REQUIREMENTS: frozenset[str] = frozenset(
    {
        ":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions", ":equality",
        ":existential-preconditions", ":universal-preconditions", ":quantified-preconditions",
        ":conditional-effects", ":fluents", ":numeric-fluents", ":object-fluents", ":adl",
        ":durative-actions", ":duration-inequalities", ":continuous-effects", ":derived-predicates",
        ":timed-initial-literals", ":preferences", ":constraints", ":action-costs",
        ":domain-axioms", ":action-expansions", ":foreach-expansions", ":dag-expansions",
        ":subgoals-through-axioms", ":safety-constraints", ":expression-evaluation",
        ":open-world", ":true-negation", ":ucpop",
        # HDDL
        ":hierarchy", ":htn", ":method-preconditions",
    }
)

#: feature -> the flags that enable it
_ENABLED_BY: dict[str, tuple[str, ...]] = {
    "negative-preconditions": (":negative-preconditions", ":adl"),
    "equality": (":equality", ":adl"),
    "disjunctive-preconditions": (":disjunctive-preconditions", ":adl"),
    "existential-preconditions": (":existential-preconditions", ":quantified-preconditions", ":adl"),
    "universal-preconditions": (":universal-preconditions", ":quantified-preconditions", ":adl"),
    "conditional-effects": (":conditional-effects", ":adl"),
    "numeric-fluents": (":numeric-fluents", ":fluents"),
    "action-costs": (":action-costs", ":numeric-fluents", ":fluents"),
    "method-preconditions": (":method-preconditions",),
    "typing": (":typing", ":adl"),
    "hierarchy": (":hierarchy", ":htn"),
}

_DESCRIBE: dict[str, str] = {
    "negative-preconditions": "a negated precondition",
    "equality": "equality (=)",
    "disjunctive-preconditions": "a disjunction (or / imply)",
    "existential-preconditions": "an existential precondition (exists)",
    "universal-preconditions": "a universal precondition (forall)",
    "conditional-effects": "a conditional effect (when / forall in an effect)",
    "numeric-fluents": "numeric fluents",
    "action-costs": "action costs (total-cost)",
    "method-preconditions": "a method precondition",
    "typing": "typed parameters or :types",
    "hierarchy": "compound tasks and methods",
}


def check_requirements(ck: Checker, domain: Domain, problem: Problem | None = None) -> None:
    declared = {key(r) for r in domain.requirements}
    items: list[tuple[str, str]] = [(r, "domain") for r in domain.requirements]
    if problem is not None:
        declared |= {key(r) for r in problem.requirements}
        items += [(r, f"problem {problem.name}") for r in problem.requirements]
    for r, where in items:
        k = key(r)
        if k not in KNOWN_REQUIREMENTS:
            ck.emit(
                "H501",
                f"unknown requirement '{r}'",
                (domain.span if where == "domain" else (problem.span if problem else None)),
                context="requirements" if where == "domain" else f"{where} requirements",
                hint=suggest(r, sorted(KNOWN_REQUIREMENTS)),
            )
    if domain.types or any(p.type is not None for p in _typed_params(domain)):
        ck.use("typing", domain.types[0].span if domain.types else domain.span, "types")
    if domain.tasks or domain.methods:
        first = domain.tasks[0] if domain.tasks else domain.methods[0]
        ck.use("hierarchy", first.span, f"task {first.name}" if domain.tasks else f"method {first.name}")
    for feature, (span, context) in sorted(ck.features.items()):
        flags = _ENABLED_BY.get(feature)
        if flags is None or declared.intersection(flags):
            continue
        ck.emit(
            "H502",
            f"the domain uses {_DESCRIBE[feature]}, but the requirement {flags[0]} is not declared",
            span,
            context=context,
            hint=f"add {flags[0]} to (:requirements ...)",
        )


def _typed_params(domain: Domain) -> list[Parameter]:
    out: list[Parameter] = list(domain.constants)
    for p in domain.predicates:
        out.extend(p.parameters)
    for a in domain.actions:
        out.extend(a.parameters)
    return out
