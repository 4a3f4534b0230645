"""Checks inside actions, tasks and methods: parameters, formulas, method heads and task
networks (subtasks defined, their arity and argument types)."""

from __future__ import annotations

from ..ast import Action, Method, Subtask, Task, TaskNetwork, Var, key
from .context import Checker, related
from .formulas import check_formula
from .names import check_duplicate_params
from .orderings import check_network_ids
from .symbols import suggest
from .types import check_argument, check_declared_types
from .variables import Frame, check_unused, term_types

__all__ = ["check_action", "check_method", "check_network", "check_task"]


def check_action(ck: Checker, a: Action) -> None:
    ctx = f"action {a.name}"
    check_duplicate_params(ck, a.parameters, "parameter", ctx)
    check_declared_types(ck, a.parameters, "parameter", ctx, f"action '{a.name}'")
    fr = Frame(ck.scope(a.parameters), ctx, ck.symbols.constants, f"action '{a.name}'")
    check_formula(ck, a.precondition, fr)
    check_formula(ck, a.effect, fr, effect=True)
    check_unused(ck, a.parameters, fr)


def check_task(ck: Checker, t: Task) -> None:
    ctx = f"task {t.name}"
    check_duplicate_params(ck, t.parameters, "parameter", ctx)
    check_declared_types(ck, t.parameters, "parameter", ctx, f"task '{t.name}'")
    if t.precondition is not None or t.effect is not None:
        fr = Frame(ck.scope(t.parameters), ctx, ck.symbols.constants, f"task '{t.name}'")
        check_formula(ck, t.precondition, fr)
        check_formula(ck, t.effect, fr, effect=True)


def check_method(ck: Checker, m: Method) -> None:
    ctx = f"method {m.name}"
    syms = ck.symbols
    check_duplicate_params(ck, m.parameters, "parameter", ctx)
    check_declared_types(ck, m.parameters, "parameter", ctx, f"method '{m.name}'")
    fr = Frame(ck.scope(m.parameters), ctx, syms.constants, f"method '{m.name}'")
    _check_head(ck, m, fr)
    if m.precondition is not None:
        ck.use("method-preconditions", m.precondition.span or m.span, ctx)
        check_formula(ck, m.precondition, fr)
    check_network(ck, m.network, fr)
    check_unused(ck, m.parameters, fr)


def _check_head(ck: Checker, m: Method, fr: Frame) -> None:
    syms = ck.symbols
    k = key(m.task)
    span = m.task_span or m.span
    task = syms.tasks.get(k)
    if task is None:
        for t in m.task_args:
            if isinstance(t, Var) and key(t.name) not in fr.scope:
                fr.reported.add(key(t.name))
                _head_var(ck, m, t, fr)
            else:
                term_types(ck, t, fr)
        action = syms.actions.get(k)
        if action is not None:
            ck.emit(
                "H117",
                f"method '{m.name}' decomposes '{m.task}', which is a primitive action, not a compound task",
                span,
                context=fr.context,
                related=related(action.span, "action declared here"),
                hint=f"declare a compound task (e.g. (:task do-{action.name} ...)) and let the method decompose it into the action",
            )
        else:
            ck.emit(
                "H116",
                f"method '{m.name}' decomposes task '{m.task}', which is not declared",
                span,
                context=fr.context,
                hint=suggest(m.task, [t.name for t in syms.tasks.values()])
                or f"declare it: (:task {m.task} :parameters (...))",
            )
        return
    expected = syms.task_types[k]
    if len(m.task_args) != len(expected):
        ck.emit(
            "H203",
            f"method '{m.name}' passes {len(m.task_args)} argument(s) to task '{task.name}', which takes {len(expected)}",
            span,
            context=fr.context,
            related=related(task.span, "task declared here"),
        )
    aligned = len(m.task_args) == len(expected)
    for i, t in enumerate(m.task_args):
        if isinstance(t, Var) and key(t.name) not in fr.scope:
            if key(t.name) not in fr.reported:
                fr.reported.add(key(t.name))
                _head_var(ck, m, t, fr)
            continue
        actual = term_types(ck, t, fr)
        if actual is None or not aligned:
            continue
        # a method may be more specific or more general than its task: only disjoint is wrong
        if syms.relation(actual, expected[i]) == 2 and syms.relation(expected[i], actual) == 2:
            check_argument(
                ck, actual, expected[i], t.span or span, f"argument {i + 1} '{t.name}'",
                f"of the head of method '{m.name}' (task '{task.name}')", task.parameters[i].span, fr.context,
            )


def _head_var(ck: Checker, m: Method, v: Var, fr: Frame) -> None:
    ck.emit(
        "H302",
        f"variable '{v.name}' in the head of method '{m.name}' is not one of its parameters",
        v.span or m.task_span or m.span,
        context=fr.context,
        hint=suggest(v.name, [p.name for p in m.parameters]) or f"add '{v.name} - TYPE' to the method's :parameters",
    )


def check_network(ck: Checker, net: TaskNetwork, fr: Frame) -> None:
    """Subtasks (defined, arity, argument types), ids, orderings and constraints."""
    for s in net.subtasks:
        check_subtask(ck, s, fr)
    check_network_ids(ck, net, fr.context)
    if net.constraints is not None:
        check_formula(ck, net.constraints, fr)


def check_subtask(ck: Checker, s: Subtask, fr: Frame) -> None:
    syms = ck.symbols
    k = key(s.task)
    task = syms.tasks.get(k)
    decl: Task | Action
    if task is not None:
        decl, expected, kind = task, syms.task_types[k], "task"
    else:
        action = syms.actions.get(k)
        if action is None:
            for t in s.args:
                term_types(ck, t, fr)
            names = [x.name for x in syms.tasks.values()] + [x.name for x in syms.actions.values()]
            ck.emit(
                "H115",
                f"subtask '{s.task}' is neither a declared task nor an action",
                s.span,
                context=fr.context,
                hint=suggest(s.task, names) or f"declare it as (:task {s.task} :parameters (...)) and give it methods",
            )
            return
        decl, expected, kind = action, syms.action_types[k], "action"
    if len(s.args) != len(expected):
        for t in s.args:
            term_types(ck, t, fr)
        sig = " ".join(p.name for p in decl.parameters)
        ck.emit(
            "H202",
            f"{kind} '{decl.name}' takes {len(expected)} argument{'s' if len(expected) != 1 else ''}, "
            f"but the subtask gives {len(s.args)}",
            s.span,
            context=fr.context,
            related=related(decl.span, f"declared here: ({decl.name}{' ' + sig if sig else ''})"),
        )
        return
    for i, (t, exp) in enumerate(zip(s.args, expected, strict=False)):
        actual = term_types(ck, t, fr)
        if actual is None or exp == ("object",):
            continue
        check_argument(
            ck, actual, exp, t.span or s.span, f"argument {i + 1} '{t.name}'",
            f"of {kind} '{decl.name}'", decl.parameters[i].span, fr.context,
        )


