"""Goal problems: HDDL problems made from PDDL problems, so generated domains can be evaluated
without writing an HDDL problem by hand.

Two constructions (see ``docs/goal-problems.md``):

*task mapping* (when annotated tasks are given, e.g. the study's ``*_predefined_tasks.pddl``):
    each positive atom of the goal is mapped to the domain tasks whose annotated effects unify
    with it; the initial task network holds one task per mapped atom, ordered where the tasks
    suggest an order (a task whose effect another task needs comes first; an atom about an
    object comes before atoms that use the object as a support, so Blocksworld towers are built
    bottom-up).  By default (``order="total"``) the network is then totally ordered — a
    topological order of those dependencies, ties broken by the order of the goal's atoms —
    because an unordered network of n goal tasks lets every planner interleave them in n! ways
    (the study's hand-written problems listed their tasks in order too); ``order="partial"``
    keeps only the dependencies.  The ``:goal`` is kept.
*wrapper* (otherwise, or when no goal atom maps to a task):
    a new compound task ``achieve-goals`` with one method without precondition or subtasks and
    one method per root task (parameters: the root task's) whose subtasks are that root task and
    then ``achieve-goals`` again; the network is ``(achieve-goals)`` and the ``:goal`` is the PDDL
    goal.  A domain solves the problem exactly when some sequence of root-task instances reaches
    the goal.  HDDL problems cannot declare tasks, so this construction extends the domain: use
    :func:`goal_domain_and_problem` (or :func:`goal_domain`, which depends on the domain only and
    is the same for every problem).

Names are written as the domain spells them (PANDA compares names case-sensitively) and objects
as the problem declares them.  A flawed PDDL problem (undeclared object or type, a goal that is
missing or not over the domain's predicates, unreadable text) raises :class:`GoalProblemError`
with located diagnostics.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (done ?x))
...   (:task finish :parameters (?x)) (:method m :parameters (?x) :task (finish ?x)
...   :subtasks (mark ?x)) (:action mark :parameters (?x) :effect (done ?x)))''')
>>> p = hddl.parse_problem('''(define (problem p) (:domain d) (:objects a)
...   (:init) (:goal (done a)))''')
>>> gd, gp = goal_domain_and_problem(d, p)
>>> [t.name for t in gd.tasks], [s.task for s in gp.htn.network.subtasks]
(['finish', 'achieve-goals'], ['achieve-goals'])
"""

from __future__ import annotations

import enum
import os
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from . import codes
from .ast import (
    And,
    Atom,
    Comparison,
    Const,
    Domain,
    Equals,
    Exists,
    Forall,
    Formula,
    FunctionTerm,
    Imply,
    InitialNetwork,
    Method,
    Not,
    NumericAssign,
    Or,
    Ordering,
    Parameter,
    Problem,
    Subtask,
    Task,
    TaskAnnotations,
    TaskNetwork,
    Term,
    Var,
    conjuncts,
    key,
    type_names,
)
from .diagnostics import Diagnostic, ParseError, Report, Severity
from .roots import RootMode, root_tasks
from .runtime import limits_in_force
from .source import Source, Span

#: how the tasks mapped from goal atoms are ordered in the initial network
OrderMode = Literal["total", "partial"]

__all__ = [
    "WRAPPER_TASK",
    "GoalMode",
    "GoalProblem",
    "GoalProblemError",
    "build_goal_problem",
    "goal_domain",
    "goal_domain_and_problem",
    "goal_problem",
    "wrapper_task_name",
]

#: the preferred name of the wrapper task (suffixed when the domain already uses it)
WRAPPER_TASK = "achieve-goals"


class GoalMode(str, enum.Enum):
    """How the initial task network was made."""

    TASKS = "tasks"
    WRAPPER = "wrapper"


class GoalProblemError(ValueError):
    """The PDDL problem cannot be turned into an HDDL problem; ``diagnostics`` say where and why
    (file, line, column), ``report`` holds them with the source texts for snippets.

    >>> import hddl
    >>> d = hddl.parse_domain("(define (domain d) (:predicates (p ?x)) (:task t :parameters ()))")
    >>> p = hddl.parse_problem("(define (problem q) (:domain d) (:init) (:goal (p b)))")
    >>> try:
    ...     goal_problem(d, p)
    ... except GoalProblemError as e:
    ...     print(e.diagnostics[0].code)
    H940
    """

    def __init__(self, diagnostics: Iterable[Diagnostic], sources: dict[str, Source] | None = None):
        self.report = Report(list(diagnostics), dict(sources or {}))
        self.diagnostics = self.report.diagnostics
        first = self.report.errors[0] if self.report.errors else None
        super().__init__(str(first) if first else "invalid PDDL problem")

    def __str__(self) -> str:
        return self.report.to_text(summary=False, min_severity=Severity.ERROR)


@dataclass(frozen=True, slots=True)
class GoalProblem:
    """A goal problem and what it needs: plan ``problem`` with ``domain``.

    ``domain`` is the input domain in :attr:`GoalMode.TASKS` mode and the domain extended with
    the wrapper task and methods in :attr:`GoalMode.WRAPPER` mode.  ``report`` holds warnings
    and infos (goal atoms no task achieves, a fallback to the wrapper).  ``mapping`` lists, per
    goal atom (as text), the task instance chosen for it in task mode.
    """

    domain: Domain
    problem: Problem
    mode: GoalMode
    report: Report = field(default_factory=Report)
    wrapper_task: str | None = None
    mapping: tuple[tuple[str, str], ...] = ()


# ------------------------------------------------------------------------------------------
# inputs


def _load_problem(pddl_problem: Problem | str | os.PathLike[str]) -> Problem:
    if isinstance(pddl_problem, Problem):
        return pddl_problem
    from .parsing import parse_problem

    try:
        return parse_problem(pddl_problem)
    except ParseError as e:
        raise GoalProblemError(e.diagnostics, e.report.sources) from None
    except OSError as e:
        raise GoalProblemError([codes.make("H945", f"cannot read the PDDL problem {os.fspath(pddl_problem)}: {e.strerror}")]) from None


def _load_tasks(tasks: TaskAnnotations | str | os.PathLike[str]) -> TaskAnnotations:
    if isinstance(tasks, TaskAnnotations):
        return tasks
    from .parsing import load

    try:
        parsed = load(tasks, kind="tasks")
    except OSError as e:
        raise GoalProblemError([codes.make("H945", f"cannot read the annotated tasks {os.fspath(tasks)}: {e.strerror}")]) from None
    # the study's tasks files have recoverable flaws (a ':parameter' typo): use what was read
    if not isinstance(parsed.node, TaskAnnotations):
        raise GoalProblemError(parsed.report.diagnostics, parsed.report.sources)
    return parsed.node


def _is_file(text: str) -> bool:
    try:
        return len(text) < 4096 and Path(text).is_file()
    except (OSError, ValueError):
        return False


# ------------------------------------------------------------------------------------------
# checking and normalising the PDDL problem


class _Names:
    """Spellings of the domain's predicates and types and of the problem's objects."""

    def __init__(self, domain: Domain, problem: Problem) -> None:
        self.predicates = {key(p.name): p for p in domain.predicates}
        self.types = {key(t.name): t.name for t in domain.types}
        for t in domain.types:
            for parent in type_names(t.parent):
                self.types.setdefault(key(parent), parent)
        self.types.setdefault("object", "object")
        self.objects: dict[str, Parameter] = {}
        for p in (*domain.constants, *problem.objects):
            self.objects.setdefault(key(p.name), p)
        self.object_types: dict[str, set[str]] = {}
        for p in (*domain.constants, *problem.objects):
            self.object_types.setdefault(key(p.name), set()).update(key(t) for t in type_names(p.type))

UndeclaredMode = Literal["error", "declare"]


def _declare_undeclared(domain: Domain, problem: Problem) -> tuple[Problem, list[Diagnostic], dict[str, str]]:
    """The problem with every object that its ``:init`` or ``:goal`` uses but never declares
    added to ``:objects``, its type inferred from the predicates that use it (PANDA declares
    such objects implicitly).  The type is the most general declared type that fits every
    argument position the object appears in; where no single such type exists the object is
    left undeclared and the reason is returned (object key -> why) for the check's H940."""
    names = _Names(domain, problem)
    parents: dict[str, set[str]] = {k: set() for k in names.types}
    for t in domain.types:
        parents.setdefault(key(t.name), set()).update(key(p) for p in type_names(t.parent))

    def ancestors(t: str) -> set[str]:
        out, stack = {t, "object"}, [t]
        while stack:
            for p in parents.get(stack.pop(), ()):
                if p not in out:
                    out.add(p)
                    stack.append(p)
        return out

    # per undeclared object: its spelling, first use and the type constraints of its uses
    uses: dict[str, tuple[str, Span | None, list[tuple[str, tuple[str, ...]]]]] = {}

    limits = limits_in_force()

    def visit(a: Atom) -> None:
        if limits is not None:
            limits.work(1)
        pred = names.predicates.get(key(a.predicate))
        if pred is None or len(pred.parameters) != len(a.args):
            return  # reported by the check itself
        for arg, param in zip(a.args, pred.parameters, strict=True):
            if isinstance(arg, Var) or key(arg.name) in names.objects:
                continue
            allowed = tuple(key(t) for t in type_names(param.type)) or ("object",)
            entry = uses.setdefault(key(arg.name), (arg.name, arg.span or a.span, []))
            entry[2].append((pred.name, allowed))

    for item in problem.init:
        if isinstance(item, Atom):
            visit(item)
    stack: list[object] = [problem.goal] if problem.goal is not None else []
    while stack:  # iterative: goals may nest deeply
        f = stack.pop()
        if isinstance(f, Atom):
            visit(f)
        elif isinstance(f, Not):
            stack.append(f.arg)
        elif isinstance(f, (And, Or)):
            stack.extend(reversed(f.args))
        elif isinstance(f, Imply):
            stack.extend((f.consequent, f.antecedent))
        elif isinstance(f, (Exists, Forall)):
            stack.append(f.body)
    if not uses:
        return problem, [], {}
    diags: list[Diagnostic] = []
    reasons: dict[str, str] = {}
    added: list[Parameter] = []
    ctx = f"problem {problem.name}"
    for k, (spelling, span, constraints) in uses.items():
        fits = [t for t in sorted(names.types)
                if all(any(c == "object" or c in ancestors(t) for c in allowed)
                       for _, allowed in constraints)]
        # the most general fitting types: those with no fitting proper ancestor
        top = [t for t in fits if not any(u != t and u in ancestors(t) for u in fits)]
        used = ", ".join(sorted({f"({p} ...)" for p, _ in constraints}))
        if len(top) != 1:
            why = ("no declared type fits all of them" if not top else
                   "both " + " and ".join(names.types[t] for t in top) + " fit")
            reasons[k] = f"its type cannot be inferred from {used}: {why}"
            continue
        type_name = names.types[top[0]]
        added.append(Parameter(spelling, None if top[0] == "object" else type_name, span))
        diags.append(codes.make(
            "H946", f"'{spelling}' is used by {used} but never declared in :objects; declared "
            f"implicitly as '{spelling} - {type_name}'", span or problem.span,
            hint=f"add '{spelling} - {type_name}' to the problem's :objects", context=ctx))
    return replace(problem, objects=(*problem.objects, *added)), diags, reasons


def _check_problem(domain: Domain, problem: Problem,
                   reasons: dict[str, str] | None = None) -> tuple[Problem, list[Diagnostic]]:
    """The problem with names in the domain's and the declarations' spelling, and its errors
    (``reasons``: why an undeclared object could not be declared implicitly, by object key)."""
    names = _Names(domain, problem)
    diags: list[Diagnostic] = []
    ctx = f"problem {problem.name}"
    # the limits of the run (hddl plan's --timeout, --memory-mb), once per object, atom, goal
    limits = limits_in_force()
    for o in problem.objects:
        if limits is not None:
            limits.work(1)
        for t in type_names(o.type):
            if key(t) not in names.types:
                diags.append(
                    codes.make("H940", f"object '{o.name}' has the type '{t}', which the domain does not declare", o.span or problem.span, context=ctx)
                )

    def term(t: Term, where: str, span: Span | None) -> Term:
        if isinstance(t, Var):
            return t
        decl = names.objects.get(key(t.name))
        if decl is None:
            diags.append(
                codes.make(
                    "H940",
                    f"{where} uses '{t.name}', which is neither declared in :objects nor a constant of the domain"
                    + (f"; {reasons[key(t.name)]}" if reasons and key(t.name) in reasons else ""),
                    t.span or span or problem.span,
                    hint=f"add '{t.name} - <type>' to :objects",
                    context=ctx,
                )
            )
            return t
        return Const(decl.name, t.span)

    def atom(a: Atom, where: str) -> Atom:
        if limits is not None:
            limits.work(1)
        pred = names.predicates.get(key(a.predicate))
        if pred is None:
            diags.append(
                codes.make("H942", f"{where} uses the predicate '{a.predicate}', which the domain does not declare", a.span or problem.span, context=ctx)
            )
            return replace(a, args=tuple(term(t, where, a.span) for t in a.args))
        if len(pred.parameters) != len(a.args):
            diags.append(
                codes.make(
                    "H942",
                    f"{where}: '{pred.name}' takes {len(pred.parameters)} argument(s), ({a.predicate} ...) gives {len(a.args)}",
                    a.span or problem.span,
                    context=ctx,
                )
            )
        return replace(a, predicate=pred.name, args=tuple(term(t, where, a.span) for t in a.args))

    def formula(f: Formula, where: str) -> Formula:
        if isinstance(f, Atom):
            return atom(f, where)
        if isinstance(f, Not):
            return replace(f, arg=formula(f.arg, where))
        if isinstance(f, (And, Or)):
            return replace(f, args=tuple(formula(a, where) for a in f.args))
        if isinstance(f, Imply):
            return replace(f, antecedent=formula(f.antecedent, where), consequent=formula(f.consequent, where))
        if isinstance(f, (Exists, Forall)):
            return replace(f, body=formula(f.body, where))
        if isinstance(f, Equals):
            return replace(f, left=term(f.left, where, f.span), right=term(f.right, where, f.span))
        if isinstance(f, Comparison):
            return f
        diags.append(
            codes.make("H941", f"{where} holds {type(f).__name__.lower()}, which is no condition", getattr(f, "span", None) or problem.span, context=ctx)
        )
        return f

    init: list[Atom | NumericAssign] = []
    for item in problem.init:
        init.append(atom(item, "the :init") if isinstance(item, Atom) else item)
    goal = problem.goal
    if goal is None:
        diags.append(
            codes.make("H941", f"the PDDL problem '{problem.name}' has no :goal", problem.span, context=ctx)
        )
    else:
        goal = formula(goal, "the :goal")
        if isinstance(goal, And) and not goal.args:
            diags.append(codes.make("H941", "the :goal is empty", goal.span or problem.span, context=ctx))
        for v in sorted(_free_vars(goal)):
            diags.append(codes.make("H941", f"the :goal uses the variable {v} outside a quantifier", goal.span or problem.span, context=ctx))
    return replace(problem, init=tuple(init), goal=goal), diags


def _free_vars(f: Formula | None) -> set[str]:
    out: set[str] = set()
    if f is None:
        return out
    if isinstance(f, Atom):
        out.update(a.name for a in f.args if isinstance(a, Var))
    elif isinstance(f, Equals):
        out.update(t.name for t in (f.left, f.right) if isinstance(t, Var))
    elif isinstance(f, Not):
        out |= _free_vars(f.arg)
    elif isinstance(f, (And, Or)):
        for a in f.args:
            out |= _free_vars(a)
    elif isinstance(f, Imply):
        out |= _free_vars(f.antecedent) | _free_vars(f.consequent)
    elif isinstance(f, (Exists, Forall)):
        bound = {key(p.name) for p in f.parameters}
        out |= {v for v in _free_vars(f.body) if key(v) not in bound}
    elif isinstance(f, Comparison):
        for e in (f.left, f.right):
            if isinstance(e, FunctionTerm):
                out.update(a.name for a in e.args if isinstance(a, Var))
    return out


# ------------------------------------------------------------------------------------------
# the wrapper


def _fresh(base: str, taken: set[str]) -> str:
    name = base
    n = 1
    while key(name) in taken:
        n += 1
        name = f"{base}-{n}"
    taken.add(key(name))
    return name


def _taken_names(domain: Domain) -> set[str]:
    names: set[str] = {key(t.name) for t in domain.tasks}
    names.update(key(a.name) for a in domain.actions)
    names.update(key(m.name) for m in domain.methods)
    return names


def wrapper_task_name(domain: Domain) -> str:
    """``achieve-goals``, or ``achieve-goals-2``, ... when the domain already uses the name.

    >>> wrapper_task_name(Domain("d", tasks=(Task("Achieve-Goals"),)))
    'achieve-goals-2'
    """
    taken = _taken_names(domain)
    return _fresh(WRAPPER_TASK, taken)


def _sequence_roots(domain: Domain, chosen: list[Task]) -> set[str]:
    """Keys of the root tasks whose every method is a totally ordered sequence of root tasks
    (``(seq ?a ?b) -> (build ?a) (move ?b)``, each argument a method parameter of the
    sub-root's parameter type): whatever such a task reaches, the wrapper reaches by doing
    those roots one after another, so it needs no wrapper method of its own -- each such
    method multiplies the instances every wrapper step tries, and a plan through the
    sub-roots is as good.  By induction over refinements this holds for sequences of such
    tasks too (a finite refinement bottoms out in roots with other methods, or in empty
    ones, which change nothing)."""
    roots = {key(t.name): t for t in chosen}
    by_task: dict[str, list[Method]] = {}
    for m in domain.methods:
        by_task.setdefault(key(m.task), []).append(m)

    def arg_fits(arg: Term, method: Method, param: Parameter) -> bool:
        if not isinstance(arg, Var):
            return False
        decl = next((p for p in method.parameters if key(p.name) == key(arg.name)), None)
        if decl is None:
            return False
        wanted = {key(t) for t in type_names(param.type)}
        return "object" in wanted or {key(t) for t in type_names(decl.type)} == wanted

    def pure(m: Method) -> bool:
        net = m.network
        if len(net.subtasks) > 1 and not net.ordered:
            return False
        for st in net.subtasks:
            sub = roots.get(key(st.task))
            if sub is None or len(st.args) != len(sub.parameters):
                return False
            if not all(arg_fits(a, m, p) for a, p in zip(st.args, sub.parameters, strict=True)):
                return False
        return True

    return {k for k, t in roots.items() if by_task.get(k) and all(pure(m) for m in by_task[k])}


def goal_domain(domain: Domain, *, roots: RootMode | str = "auto") -> Domain:
    """The domain extended with the wrapper task and its methods (the same for every problem).

    A root task whose every method is a totally ordered sequence of root tasks gets no wrapper
    method: the wrapper reaches what it reaches through those roots, one wrapper step each.

    Raises :class:`GoalProblemError` (H943) when the domain has no compound task.

    >>> d = Domain("d", tasks=(Task("go", (Parameter("?x"),)),))
    >>> [m.name for m in goal_domain(d).methods]
    ['m-achieve-goals-done', 'm-achieve-goals-go']
    """
    chosen = root_tasks(domain, roots)
    if not chosen:
        raise GoalProblemError(
            [codes.make("H943", f"the domain '{domain.name}' has no compound task to build a goal problem from", domain.span, context=f"domain {domain.name}")]
        )
    taken = _taken_names(domain)
    wrapper = _fresh(WRAPPER_TASK, taken)
    methods: list[Method] = [
        Method(
            _fresh(f"m-{wrapper}-done", taken),
            (),
            wrapper,
            (),
            TaskNetwork((), ordered=True),
        )
    ]
    redundant = _sequence_roots(domain, chosen)
    for root in chosen:
        if key(root.name) in redundant:
            continue
        params = tuple(Parameter(p.name, p.type) for p in root.parameters)
        methods.append(
            Method(
                _fresh(f"m-{wrapper}-{root.name}", taken),
                params,
                wrapper,
                (),
                TaskNetwork(
                    (
                        Subtask(root.name, tuple(Var(p.name) for p in params)),
                        Subtask(wrapper),
                    ),
                    ordered=True,
                ),
            )
        )
    requirements = domain.requirements
    if not any(key(r) == ":hierarchy" for r in requirements):
        requirements = (*requirements, ":hierarchy")
    return replace(
        domain,
        requirements=requirements,
        tasks=(*domain.tasks, Task(wrapper)),
        methods=(*domain.methods, *methods),
    )


# ------------------------------------------------------------------------------------------
# task mapping


@dataclass(slots=True)
class _Mapped:
    goal: Atom
    task: Task
    #: case-folded task parameter name -> object spelling (unbound parameters are absent)
    binding: dict[str, str]
    annotation: Task


def _unify_atom(pattern: Atom, goal: Atom, binding: dict[str, str]) -> bool:
    if key(pattern.predicate) != key(goal.predicate) or len(pattern.args) != len(goal.args):
        return False
    for t, g in zip(pattern.args, goal.args, strict=True):
        if isinstance(g, Var):
            return False
        if isinstance(t, Var):
            old = binding.get(key(t.name))
            if old is None:
                binding[key(t.name)] = g.name
            elif key(old) != key(g.name):
                return False
        elif key(t.name) != key(g.name):
            return False
    return True


def _positive_effects(f: Formula | None) -> list[Atom]:
    return [c for c in conjuncts(f) if isinstance(c, Atom)]


def _positive_preconditions(f: Formula | None) -> list[Atom]:
    return [c for c in conjuncts(f) if isinstance(c, Atom)]


def _object_fits(names: _Names, domain: Domain, obj: str, param: Parameter) -> bool:
    wanted = {key(t) for t in type_names(param.type)}
    if "object" in wanted:
        return True
    parents: dict[str, set[str]] = {}
    for decl in domain.types:
        parents.setdefault(key(decl.name), set()).update(key(p) for p in type_names(decl.parent))
    todo = list(names.object_types.get(key(obj), set()))
    seen: set[str] = set()
    while todo:
        t = todo.pop()
        if t in wanted:
            return True
        if t in seen:
            continue
        seen.add(t)
        todo.extend(parents.get(t, set()))
    return False


def _map_goals(
    domain: Domain, problem: Problem, annotations: TaskAnnotations, names: _Names
) -> tuple[list[_Mapped], list[Atom]]:
    """For each positive goal atom the best task whose annotated effect unifies with it."""
    mapped: list[_Mapped] = []
    unmapped: list[Atom] = []
    limits = limits_in_force()
    for g in conjuncts(problem.goal):
        if limits is not None:
            limits.work(1 + len(annotations.tasks))
        if not isinstance(g, Atom):
            continue
        best: tuple[int, int, _Mapped] | None = None
        for order, ann in enumerate(annotations.tasks):
            task = domain.task(ann.name)
            if task is None or len(task.parameters) != len(ann.parameters):
                continue
            for eff in _positive_effects(ann.effect):
                b: dict[str, str] = {}
                if not _unify_atom(eff, g, b):
                    continue
                # annotation parameters -> the domain task's parameters (by position)
                binding: dict[str, str] = {}
                ok = True
                for ap, tp in zip(ann.parameters, task.parameters, strict=True):
                    v = b.get(key(ap.name))
                    if v is None:
                        continue
                    if not _object_fits(names, domain, v, tp):
                        ok = False
                        break
                    binding[key(tp.name)] = v
                if not ok:
                    continue
                free = len(task.parameters) - len(binding)
                cand = (free, order, _Mapped(g, task, binding, ann))
                if best is None or cand[:2] < best[:2]:
                    best = cand
                break
        if best is None:
            unmapped.append(g)
            continue
        mapped.append(best[2])
    return _covered_once(mapped), unmapped


def _covered_once(mapped: list[_Mapped]) -> list[_Mapped]:
    """Drop a task whose goal atom another (fully bound) task achieves as well: one task
    instance achieving several goal atoms is needed once."""

    def free(m: _Mapped) -> int:
        return len(m.task.parameters) - len(m.binding)

    goals = [(key(m.goal.predicate), tuple(key(t.name) for t in m.goal.args)) for m in mapped]
    effects = [_instantiate(_positive_effects(m.annotation.effect), m.annotation, m) for m in mapped]
    keep: list[_Mapped] = []
    limits = limits_in_force()
    for i, m in enumerate(mapped):
        if limits is not None:
            limits.work(len(mapped))
        covered = any(
            j != i
            and free(mapped[j]) == 0
            and (free(mapped[j]), j) < (free(m), i)
            and any(e == goals[i] for e in effects[j])
            for j in range(len(mapped))
        )
        if not covered:
            keep.append(m)
    return keep


def _instantiate(atoms: list[Atom], ann: Task, m: _Mapped) -> list[tuple[str, tuple[str | None, ...]]]:
    by_ann = {key(ap.name): m.binding.get(key(tp.name)) for ap, tp in zip(ann.parameters, m.task.parameters, strict=True)}
    out: list[tuple[str, tuple[str | None, ...]]] = []
    for a in atoms:
        args: list[str | None] = []
        for t in a.args:
            if isinstance(t, Var):
                v = by_ann.get(key(t.name))
                args.append(key(v) if v is not None else None)
            else:
                args.append(key(t.name))
        out.append((key(a.predicate), tuple(args)))
    return out


def _may_equal(a: tuple[str, tuple[str | None, ...]], b: tuple[str, tuple[str | None, ...]]) -> bool:
    return a[0] == b[0] and len(a[1]) == len(b[1]) and all(x is None or y is None or x == y for x, y in zip(a[1], b[1], strict=True))


def _order(mapped: list[_Mapped]) -> list[tuple[int, int]]:
    """Ordering edges between mapped goals (acyclic, transitively reduced)."""
    n = len(mapped)
    candidates: list[tuple[int, int]] = []
    effects = [_instantiate(_positive_effects(m.annotation.effect), m.annotation, m) for m in mapped]
    needs = [_instantiate(_positive_preconditions(m.annotation.precondition), m.annotation, m) for m in mapped]
    limits = limits_in_force()
    # a task whose effect another task's precondition needs comes first
    for i in range(n):
        if limits is not None:
            limits.work(n)
        for j in range(n):
            if i != j and any(_may_equal(e, p) for e in effects[i] for p in needs[j]):
                candidates.append((i, j))
    # support: the atom about an object (its first argument) before atoms that use the object
    # as a later argument -- e.g. (on-table a) < (on b a) < (on c b): towers bottom-up
    for i in range(n):
        if limits is not None:
            limits.work(n)
        gi = mapped[i].goal
        if not gi.args:
            continue
        subject = key(gi.args[0].name)
        for j in range(n):
            gj = mapped[j].goal
            if i != j and any(key(t.name) == subject for t in gj.args[1:]):
                candidates.append((i, j))
    succ: dict[int, set[int]] = {i: set() for i in range(n)}

    def reaches(a: int, b: int) -> bool:
        todo, seen = [a], set()
        while todo:
            x = todo.pop()
            if x == b:
                return True
            if x in seen:
                continue
            seen.add(x)
            todo.extend(succ[x])
        return False

    for i, j in candidates:
        if limits is not None:
            limits.work(n)  # a walk of the edges so far
        if j not in succ[i] and not reaches(j, i):
            succ[i].add(j)
    # transitive reduction
    edges: list[tuple[int, int]] = []
    for i in range(n):
        for j in sorted(succ[i]):
            if limits is not None:
                limits.work(n * len(succ[i]))
            others = succ[i] - {j}
            if not any(reaches(k, j) for k in others):
                edges.append((i, j))
    return edges


def _task_network(
    domain: Domain, problem: Problem, mapped: list[_Mapped], names: _Names, *, total_order: bool = False
) -> InitialNetwork:
    params: list[Parameter] = []
    taken: set[str] = set()
    subtasks: list[Subtask] = []
    for i, m in enumerate(mapped):
        args: list[Term] = []
        for p in m.task.parameters:
            v = m.binding.get(key(p.name))
            if v is not None:
                decl = names.objects.get(key(v))
                args.append(Const(decl.name if decl else v))
            else:
                fresh = _fresh(f"{p.name}-{i + 1}", taken)
                params.append(Parameter(fresh, p.type))
                args.append(Var(fresh))
        subtasks.append(Subtask(m.task.name, tuple(args), f"task{i}"))
    edges = _order(mapped)
    n = len(mapped)
    total = n <= 1 or (len(edges) == n - 1 and all(edges[k] == (k, k + 1) for k in range(n - 1)))
    if not total:
        # a chain in another order: renumber along it
        indeg = {i: 0 for i in range(n)}
        for _, j in edges:
            indeg[j] += 1
        chain_starts = [i for i in range(n) if indeg[i] == 0]
        if len(edges) == n - 1 and len(chain_starts) == 1:
            nxt = dict(edges)
            if len(nxt) == n - 1:
                order = [chain_starts[0]]
                while order[-1] in nxt:
                    order.append(nxt[order[-1]])
                if len(order) == n:
                    subtasks = [replace(subtasks[i], id=f"task{k}") for k, i in enumerate(order)]
                    total = True
    if not total and total_order:
        # a topological order of the dependencies; ties go to the earlier goal atom
        preds: dict[int, set[int]] = {i: set() for i in range(n)}
        for i, j in edges:
            preds[j].add(i)
        placed: list[int] = []
        limits = limits_in_force()
        while len(placed) < n:
            if limits is not None:
                limits.work(n)
            nxt_i = min(i for i in range(n) if i not in placed and preds[i] <= set(placed))
            placed.append(nxt_i)
        subtasks = [replace(subtasks[i], id=f"task{k}") for k, i in enumerate(placed)]
        total = True
    if total:
        network = TaskNetwork(tuple(subtasks), ordered=True)
    else:
        ordering = tuple(Ordering(subtasks[i].id or "", subtasks[j].id or "") for i, j in edges)
        network = TaskNetwork(tuple(subtasks), ordering)
    return InitialNetwork(tuple(params), network)


# ------------------------------------------------------------------------------------------
# public API


def build_goal_problem(
    domain: Domain,
    pddl_problem: Problem | str | os.PathLike[str],
    *,
    tasks: TaskAnnotations | str | os.PathLike[str] | None = None,
    roots: RootMode | str = "auto",
    order: OrderMode | str = "total",
    undeclared: UndeclaredMode = "error",
) -> GoalProblem:
    """The goal problem with everything around it (:class:`GoalProblem`): the domain to plan
    with, the problem, the construction used and warnings.

    ``pddl_problem`` and ``tasks`` are ASTs, paths or text.  ``order`` (task mapping only):
    ``"total"`` (default) orders the mapped tasks totally — a topological order of the
    dependencies between them, ties broken by the order of the goal's atoms — and
    ``"partial"`` keeps only the dependencies.  Raises :class:`GoalProblemError` for a flawed
    PDDL problem or a domain without compound tasks.  ``undeclared="declare"`` declares
    objects that the ``:init`` or ``:goal`` uses without declaring them, with the type their
    uses imply (a warning, H946, names each), as PANDA does; the default ``"error"`` reports
    them (H940).
    """
    if order not in ("total", "partial"):
        raise ValueError(f"order must be 'total' or 'partial', not {order!r}")
    if undeclared not in ("error", "declare"):
        raise ValueError(f"undeclared must be 'error' or 'declare', not {undeclared!r}")
    source_problem = _load_problem(pddl_problem)
    implicit: list[Diagnostic] = []
    reasons: dict[str, str] = {}
    if undeclared == "declare":
        source_problem, implicit, reasons = _declare_undeclared(domain, source_problem)
    problem, diags = _check_problem(domain, source_problem, reasons)
    diags = [*implicit, *diags]
    errors = [d for d in diags if d.severity is Severity.ERROR]
    sources = _sources(source_problem)
    if errors:
        raise GoalProblemError(diags, sources)
    names = _Names(domain, problem)
    notes: list[Diagnostic] = list(diags)
    base = replace(
        problem,
        domain=domain.name,
        htn=None,
        comments=(),
        trailing_comments=(),
    )
    if tasks is not None:
        annotations = _load_tasks(tasks)
        mapped, unmapped = _map_goals(domain, problem, annotations, names)
        for g in unmapped:
            notes.append(
                codes.make("H944", f"no annotated task achieves the goal atom {_atom_text(g)}; it is enforced by the :goal only", g.span, context=f"problem {problem.name}")
            )
        if mapped:
            htn = _task_network(domain, problem, mapped, names, total_order=order == "total")
            mapping = tuple(
                (_atom_text(m.goal), _atom_text(Atom(s.task, s.args)))
                for m, s in zip(mapped, _match_subtasks(htn, mapped), strict=True)
            )
            return GoalProblem(domain, replace(base, htn=htn), GoalMode.TASKS, Report(notes, sources), None, mapping)
        notes.append(
            codes.make(
                "H944",
                "no goal atom is achieved by an annotated task of the domain; using the achieve-goals wrapper",
                problem.goal.span if problem.goal is not None else problem.span,
                severity=Severity.INFO,
                context=f"problem {problem.name}",
            )
        )
    extended = goal_domain(domain, roots=roots)
    wrapper = extended.tasks[-1].name
    htn = InitialNetwork((), TaskNetwork((Subtask(wrapper, (), "task0"),), ordered=True))
    return GoalProblem(extended, replace(base, htn=htn), GoalMode.WRAPPER, Report(notes, sources), wrapper)


def _match_subtasks(htn: InitialNetwork, mapped: list[_Mapped]) -> list[Subtask]:
    pool = list(htn.network.subtasks)
    out: list[Subtask] = []
    limits = limits_in_force()
    for m in mapped:
        if limits is not None:
            limits.work(len(pool))
        for s in pool:
            if key(s.task) == key(m.task.name) and all(
                isinstance(a, Var) or key(a.name) == key(m.binding.get(key(p.name), ""))
                for a, p in zip(s.args, m.task.parameters, strict=True)
            ):
                out.append(s)
                pool.remove(s)
                break
    return out


def _atom_text(a: Atom) -> str:
    return "(" + " ".join([a.predicate, *(t.name for t in a.args)]) + ")"


def _sources(problem: Problem) -> dict[str, Source]:
    path = problem.span.file if problem.span is not None else None
    if path is not None and _is_file(path):
        try:
            return {path: Source.from_path(path)}
        except OSError:
            return {}
    return {}


def goal_domain_and_problem(
    domain: Domain,
    pddl_problem: Problem | str | os.PathLike[str],
    *,
    tasks: TaskAnnotations | str | os.PathLike[str] | None = None,
    roots: RootMode | str = "auto",
    order: OrderMode | str = "total",
    undeclared: UndeclaredMode = "error",
) -> tuple[Domain, Problem]:
    """The domain to plan with and the goal problem (see the module docstring).

    In wrapper mode the domain is extended by ``achieve-goals``; with annotated tasks that map
    the goal it is ``domain`` itself.  Raises :class:`GoalProblemError` for a flawed problem.
    """
    g = build_goal_problem(domain, pddl_problem, tasks=tasks, roots=roots, order=order,
                           undeclared=undeclared)
    return g.domain, g.problem


def goal_problem(
    domain: Domain,
    pddl_problem: Problem | str | os.PathLike[str],
    *,
    tasks: TaskAnnotations | str | os.PathLike[str] | None = None,
    roots: RootMode | str = "auto",
    order: OrderMode | str = "total",
    undeclared: UndeclaredMode = "error",
) -> Problem:
    """An HDDL problem for ``domain`` made from a PDDL problem (``:objects``, ``:init`` and
    ``:goal`` kept, an initial task network added).

    In wrapper mode the problem's network is ``(achieve-goals)``, a task the domain does not
    declare: plan it with :func:`goal_domain` ``(domain, roots=roots)`` (or call
    :func:`goal_domain_and_problem`, which returns both).  Raises :class:`GoalProblemError`.

    >>> import hddl
    >>> d = hddl.parse_domain('''(define (domain d) (:predicates (done ?x))
    ...   (:task Finish :parameters (?x)) (:method m :parameters (?x) :task (Finish ?x)
    ...   :subtasks (mark ?x)) (:action mark :parameters (?x) :effect (done ?x)))''')
    >>> t = hddl.parse_tasks('''(define (tasks ts) (:task finish :parameters (?y)
    ...   :precondition () :effect (done ?y)))''')
    >>> p = goal_problem(d, "(define (problem p) (:domain d) (:objects A) (:init) (:goal (done a)))", tasks=t)
    >>> p.htn.network.subtasks
    ((task0 (Finish A)),)
    """
    return build_goal_problem(domain, pddl_problem, tasks=tasks, roots=roots, order=order,
                              undeclared=undeclared).problem
