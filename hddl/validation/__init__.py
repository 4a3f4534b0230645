"""The native validator: every mistake of a domain (and problem, plan) in one run, located and
explained for people and language models alike.

Stages (one module each): :mod:`.symbols` (tables, built once), :mod:`.names` (duplicates,
undefined types, type cycles), :mod:`.declarations` with :mod:`.formulas`, :mod:`.types` and
:mod:`.variables` (arity, argument types, variables inside actions, tasks and methods),
:mod:`.orderings`, :mod:`.requirements`, :mod:`.hierarchy` (the task decomposition graph),
:mod:`.problem` and :mod:`.against` (comparison with a PDDL domain).

>>> import hddl
>>> r = hddl.validate('''(define (domain d) (:requirements :hierarchy)
...   (:predicates (p ?x))
...   (:task t :parameters (?x))
...   (:method m :parameters (?x) :task (t ?x) :ordered-subtasks (and (a ?x ?x)))
...   (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))''')
>>> [d.code for d in r.errors]
['H202']
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .. import codes
from ..ast import Domain, Plan, Problem
from ..diagnostics import Diagnostic, Report, Severity
from ..source import Source
from .against import check_against
from .context import Checker
from .declarations import check_action, check_method, check_task
from .hierarchy import check_hierarchy, decomposition_graph
from .names import check_declarations
from .problem import check_problem
from .requirements import check_requirements
from .symbols import Symbols

__all__ = ["Symbols", "decomposition_graph", "load_input", "validate"]

Input = Any  # an AST node, HDDL text, or a path (str or os.PathLike)


def _looks_like_path(x: object) -> bool:
    if isinstance(x, os.PathLike):
        return True
    if isinstance(x, str):
        return "(" not in x and "\n" not in x and len(x) < 4096
    return False


def load_input(
    x: Input,
    kind: str,
    expected: type,
    sources: dict[str, Source],
    diagnostics: list[Diagnostic],
    label: str | None = None,
) -> Any:
    """An AST of type `expected` from an AST, text or a path; syntax (and I/O) diagnostics are
    appended, the source is recorded; None when nothing usable could be built."""
    if isinstance(x, expected):
        return x
    if isinstance(x, Domain | Problem | Plan):
        diagnostics.append(
            codes.make("H001", f"expected a {kind}, got a {type(x).__name__.lower()}", getattr(x, "span", None))
        )
        return None
    filename: str | None = None
    if _looks_like_path(x):
        path = Path(os.fspath(x))
        try:
            src = Source.from_path(path)
        except OSError as e:
            diagnostics.append(
                codes.make("H001", f"cannot read {kind} file '{path}': {e.strerror or e}", None)
            )
            return None
        # the Source itself: it carries the bytes that were not valid UTF-8 (reported as H040)
        text: str | Source = Source(src.text, str(x), invalid=src.invalid)
        filename = str(x)
    elif isinstance(x, str):
        # texts get a name of their own, so a domain's and a problem's snippets never mix
        text, filename = x, label or f"<{kind}>"
    else:
        diagnostics.append(codes.make("H001", f"cannot validate a {type(x).__name__} as a {kind}", None))
        return None
    node: object
    try:
        node = _parse(text, kind, filename, sources, diagnostics)
    except Exception as e:  # a parser crash must not escape validate()
        diagnostics.append(
            codes.make("H999", f"internal error in the {kind} parser: {type(e).__name__}: {e}", None, context="parser")
        )
        return None
    return node if isinstance(node, expected) else None


def _parse(
    text: str | Source, kind: str, filename: str | None, sources: dict[str, Source], diagnostics: list[Diagnostic]
) -> object:
    from ..parsing import load

    node: object
    if kind == "plan":
        from ..parsing import load_plan

        node, rep = load_plan(text if isinstance(text, Source) else Source(text, filename))
        diagnostics.extend(rep.diagnostics)
        sources.update(rep.sources)
    else:
        parsed = load(text if isinstance(text, Source) else Source(text, filename), kind=kind)  # type: ignore[arg-type]
        diagnostics.extend(parsed.report.diagnostics)
        sources.update(parsed.report.sources)
        sources.setdefault(parsed.source.path or "<string>", parsed.source)
        node = parsed.node
    return node


def _guard(diagnostics: list[Diagnostic], stage: str, fn: Callable[[], None]) -> None:
    """Run one stage; a crash becomes an H999 diagnostic instead of an exception."""
    try:
        fn()
    except Exception as e:  # the validator never raises on input, even on its own bugs
        import traceback

        last = traceback.extract_tb(e.__traceback__)[-1]
        diagnostics.append(
            codes.make(
                "H999",
                f"internal error in the {stage} check: {type(e).__name__}: {e} "
                f"({Path(last.filename).name}:{last.lineno})",
                None,
                context="validator",
            )
        )


def validate(
    domain: Input,
    problem: Input | None = None,
    *,
    plan: Input | None = None,
    against: Input | None = None,
    strict: bool = False,
    texts: Mapping[str, Source] | None = None,
) -> Report:
    """Validate a domain, and optionally a problem, a plan and a comparison PDDL domain.

    Each argument may be an AST, HDDL text, or a path.  Never raises on bad input: syntax errors,
    unreadable files and every semantic finding are diagnostics of the returned
    :class:`~hddl.diagnostics.Report` (sorted, with ``sources`` filled for snippets).
    ``strict=True`` turns actions used by no method (H601) into errors.  ``texts`` gives the
    sources of inputs passed as ASTs (keyed by their spans' file names), so that findings point
    at names rather than whole declarations and carry snippets (the language server uses it).

    >>> import hddl
    >>> r = hddl.validate("(define (domain d) (:predicates (p)) (:action a :effect (q)))")
    >>> r.errors[0].code, r.errors[0].message
    ('H114', "predicate 'q' is not declared")
    """
    diags: list[Diagnostic] = []
    sources: dict[str, Source] = dict(texts or {})
    dom = load_input(domain, "domain", Domain, sources, diags)
    prob = load_input(problem, "problem", Problem, sources, diags) if problem is not None else None
    pddl = load_input(against, "domain", Domain, sources, diags, "<against>") if against is not None else None
    plan_node = load_input(plan, "plan", Plan, sources, diags) if plan is not None else None
    if dom is None:
        return _finish(diags, sources)

    syms = Symbols.of(dom, prob)
    ck = Checker(dom, syms, prob, strict, sources=sources)

    def declarations() -> None:
        for a in dom.actions:
            check_action(ck, a)
        for t in dom.tasks:
            check_task(ck, t)
        for m in dom.methods:
            check_method(ck, m)

    _guard(ck.diagnostics, "names", lambda: check_declarations(ck))
    _guard(ck.diagnostics, "declarations", declarations)
    if prob is not None:
        _guard(ck.diagnostics, "problem", lambda: check_problem(ck, prob))
    _guard(ck.diagnostics, "requirements", lambda: check_requirements(ck, dom, prob))
    _guard(ck.diagnostics, "hierarchy", lambda: check_hierarchy(ck, dom, prob))
    if pddl is not None:
        _guard(ck.diagnostics, "against", lambda: check_against(ck, pddl))
    diags.extend(ck.diagnostics)

    if plan is not None:
        if problem is None:
            diags.append(codes.make("H703", "a plan was given without a problem to verify it against", None))
        elif plan_node is not None and prob is not None:
            if any(d.severity is Severity.ERROR for d in diags):
                diags.append(
                    codes.make("H704", "the plan was not verified because the domain or problem has errors", plan_node.span)
                )
            else:
                _guard(diags, "plan", lambda: _verify(diags, sources, dom, prob, plan_node))
    return _finish(diags, sources)


def _verify(diags: list[Diagnostic], sources: dict[str, Source], d: Domain, p: Problem, plan: Plan) -> None:
    from ..verification import verify

    rep = verify(d, p, plan)
    diags.extend(rep.diagnostics)
    for k, v in rep.sources.items():
        sources.setdefault(k, v)


def _finish(diags: list[Diagnostic], sources: dict[str, Source]) -> Report:
    # ASTs built elsewhere still have file spans: load those files for snippets when they exist
    checked: set[str] = set()
    for d in diags:
        for span in (d.span, *(r.span for r in d.related)):
            f = span.file if span is not None else None
            if not f or f in sources or f in checked:
                continue
            checked.add(f)
            if os.path.isfile(f):
                with contextlib.suppress(OSError):
                    sources[f] = Source.from_path(f)
    return Report(diags, sources)
