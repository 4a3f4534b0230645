"""The plan checker behind :func:`hddl.verify`.

Two parts, both on the lifted :class:`~hddl.verification.world.World` (no grounding, nothing from the
planner):

* executability: every primitive step names an action with fitting arguments, its precondition
  holds in the state reached so far, and the final state satisfies the problem's ``:goal``;
* the hierarchy: the decomposition section is a valid refinement of the initial task network.
  Each decomposition line's method decomposes the line's task with consistently bound
  parameters; its children match the method's subtasks one-to-one; each id is refined exactly
  once and reached from the ``root`` line; orderings hold over the primitive positions; method
  preconditions hold at a point where the method can be applied.

Method preconditions follow PANDA, which compiles a precondition into a primitive step ordered
after everything that precedes the task and before all its subtasks.  So a precondition must hold
in some state after the last primitive step ordered before the task and no later than the state
just before its first primitive descendant (for a method without primitive descendants: no later
than the first primitive step ordered after it), and a method's precondition point is not later
than those of its subtasks.  The checker picks the earliest such state for each method, top
down, which finds an assignment whenever one exists.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field

from .. import codes
from ..ast import (
    And,
    Atom,
    Comparison,
    Decomposition,
    Domain,
    Equals,
    Exists,
    Forall,
    Formula,
    FunctionTerm,
    Imply,
    Method,
    Not,
    Or,
    Parameter,
    Plan,
    PlanStep,
    Problem,
    Subtask,
    TaskNetwork,
    Term,
    Var,
    When,
    key,
)
from ..diagnostics import Diagnostic, Related, Report
from ..source import Source, Span
from .world import StateLog, Unbound, World

__all__ = ["verify"]

_CONTEXT = "plan"
#: a pending recursive call of ``_Checker._visit``: (app, applied, lb, lo, hi, path)
_Call = tuple["_Applied", dict[int, "_Applied"], int, int, int, set[int]]
#: matchings of children to subtasks tried per task before giving up on the orderings
_MAX_MATCHINGS = 256


@dataclass(slots=True)
class _Node:
    """One plan line that defines an id."""

    id: int
    line: PlanStep | Decomposition
    #: position in the primitive plan (steps only)
    pos: int = -1

    @property
    def primitive(self) -> bool:
        return isinstance(self.line, PlanStep)

    @property
    def name(self) -> str:
        return self.line.name if isinstance(self.line, PlanStep) else self.line.task

    @property
    def args(self) -> tuple[str, ...]:
        return self.line.args

    @property
    def span(self) -> Span | None:
        return self.line.span

    def describe(self) -> str:
        kind = "step" if self.primitive else "task"
        return f"{kind} {self.id} ({' '.join([self.name, *self.args])})"


@dataclass(slots=True)
class _Applied:
    """A checked method application (or the initial network, ``node`` None)."""

    node: _Node | None
    method: Method | None
    network: TaskNetwork
    params: tuple[Parameter, ...]
    binding: dict[str, str]
    #: subtask index -> child id; empty when the children could not be matched
    assignment: dict[int, int] = field(default_factory=dict)
    #: children ids in plan order (used when there is no assignment)
    children: tuple[int, ...] = ()


def _load_plan(plan: Plan | str | os.PathLike[str]) -> tuple[Plan | None, Report]:
    """The plan AST from an AST, a path or plan text; reading problems in the report."""
    if isinstance(plan, Plan):
        return plan, Report([])
    from ..parsing import load_plan

    if (
        isinstance(plan, str)
        and "\n" not in plan
        and "==>" not in plan
        and (os.sep in plan or plan.endswith((".plan", ".txt", ".hddl")))
        and not os.path.exists(plan)
    ):
        return None, Report([codes.make("H900", f"no such plan file: {plan}")])
    try:
        parsed, report = load_plan(plan)
    except OSError as e:
        return None, Report([codes.make("H900", f"cannot read the plan file {os.fspath(plan)}: {e.strerror}")])
    if parsed is None or not report.ok:
        if not report.errors:
            report.extend([codes.make("H900", "the plan could not be read")])
        return None, report
    return parsed, report


def _formula_vars(f: Formula | None, out: set[str]) -> set[str]:
    """Case-folded names of the free variables of a formula."""
    if f is None:
        return out
    if isinstance(f, Atom):
        out.update(key(a.name) for a in f.args if isinstance(a, Var))
    elif isinstance(f, Equals):
        out.update(key(t.name) for t in (f.left, f.right) if isinstance(t, Var))
    elif isinstance(f, Not):
        _formula_vars(f.arg, out)
    elif isinstance(f, (And, Or)):
        for a in f.args:
            _formula_vars(a, out)
    elif isinstance(f, Imply):
        _formula_vars(f.antecedent, out)
        _formula_vars(f.consequent, out)
    elif isinstance(f, (Exists, Forall)):
        inner = _formula_vars(f.body, set())
        out.update(inner - {key(p.name) for p in f.parameters})
    elif isinstance(f, When):
        _formula_vars(f.condition, out)
        _formula_vars(f.effect, out)
    elif isinstance(f, Comparison):
        for e in (f.left, f.right):
            if isinstance(e, FunctionTerm):
                out.update(key(a.name) for a in e.args if isinstance(a, Var))
    return out


def _closure(network: TaskNetwork) -> tuple[set[tuple[int, int]], bool]:
    """The transitive ordering relation between subtask indices, and whether it has a cycle."""
    n = len(network.subtasks)
    succ: dict[int, set[int]] = {i: set() for i in range(n)}
    if network.ordered:
        for i in range(n - 1):
            succ[i].add(i + 1)
    else:
        index = {key(s.id): i for i, s in enumerate(network.subtasks) if s.id is not None}
        for o in network.ordering:
            a, b = index.get(key(o.before)), index.get(key(o.after))
            if a is not None and b is not None:
                succ[a].add(b)
    pairs: set[tuple[int, int]] = set()
    cyclic = False
    for i in range(n):
        seen: set[int] = set()
        todo = list(succ[i])
        while todo:
            j = todo.pop()
            if j in seen:
                continue
            seen.add(j)
            todo.extend(succ[j])
        cyclic |= i in seen
        pairs.update((i, j) for j in seen if j != i)
    return pairs, cyclic


class _Checker:
    def __init__(
        self, domain: Domain, problem: Problem, plan: Plan, sources: Report, insertion: bool = False
    ) -> None:
        self.domain = domain
        #: task insertion: primitive steps outside the decomposition are inserted, not errors
        self.insertion = insertion
        self.problem = problem
        self.plan = plan
        self.world = World(domain, problem)
        #: warnings of the plan reader come first
        self.diags: list[Diagnostic] = list(sources.diagnostics)
        self.sources = sources.sources
        self.nodes: dict[int, _Node] = {}
        self.states = StateLog(self.world.initial_state())
        #: the states are known up to index len(states)-1 (simulation may stop early)
        self.steps = len(plan.steps)
        self._first: dict[int, int | None] = {}
        self._last: dict[int, int | None] = {}
        self._closures: dict[int, tuple[set[tuple[int, int]], bool]] = {}
        # name lookups by case-folded name (first declaration wins, as in Domain.action)
        self._actions = {key(a.name): a for a in reversed(domain.actions)}
        self._tasks = {key(t.name): t for t in reversed(domain.tasks)}
        self._methods = {key(m.name): m for m in reversed(domain.methods)}

    # ------------------------------------------------------------------ helpers

    def error(
        self,
        code: str,
        message: str,
        span: Span | None,
        *,
        related: tuple[Related, ...] = (),
        hint: str | None = None,
    ) -> None:
        self.diags.append(
            codes.make(code, message, span or self.plan.span, related=related, hint=hint, context=_CONTEXT)
        )

    def _root_span(self) -> Span | None:
        """The span of the ``root`` line, found in the plan's source text when there is one."""
        span = self.plan.span
        src = self.sources.get((span.file if span else None) or "<string>") if span else None
        if src is None and len(self.sources) == 1:
            src = next(iter(self.sources.values()))
        if src is not None:
            for i in range(1, src.line_count + 1):
                text = src.line_text(i)
                stripped = text.lstrip()
                if stripped[:4].casefold() == "root" and (len(stripped) == 4 or stripped[4].isspace()):
                    col = len(text) - len(stripped) + 1
                    return Span(src.path, i, col, i, len(text) + 1)
        return span

    def _closure_of(self, network: TaskNetwork) -> tuple[set[tuple[int, int]], bool]:
        got = self._closures.get(id(network))
        if got is None:
            got = _closure(network)
            self._closures[id(network)] = got
        return got

    def _where(self, index: int) -> str:
        """Words for the state with the given index."""
        if index >= len(self.plan.steps):
            return "after the last step"
        step = self.plan.steps[index]
        return f"before step {step.id} ({' '.join([step.name, *step.args])})"

    # ------------------------------------------------------------------ executability

    def simulate(self) -> None:
        world = self.world
        state = world.initial_state()
        self.states = StateLog(state)
        for i, step in enumerate(self.plan.steps):
            action = self._actions.get(key(step.name))
            where = f"step {step.id} ({' '.join([step.name, *step.args])})"
            if action is None:
                hint = None
                if key(step.name) in self._tasks:
                    hint = f"'{step.name}' is a compound task; primitive lines must name actions"
                self.error("H901", f"{where}: the domain has no action '{step.name}'", step.span, hint=hint)
                self._stopped(i)
                return
            if len(step.args) != len(action.parameters):
                self.error(
                    "H902",
                    f"{where}: action '{action.name}' takes {len(action.parameters)} argument(s), "
                    f"the step gives {len(step.args)}",
                    step.span,
                    related=self._decl(action.span, f"action '{action.name}' declared here"),
                )
                self._stopped(i)
                return
            bad = False
            for p, a in zip(action.parameters, step.args, strict=True):
                if not world.is_object(a):
                    self.error("H903", f"{where}: '{a}' is no object of the problem and no constant of the domain", step.span)
                    bad = True
                elif not world.has_type(a, p.type):
                    self.error(
                        "H904",
                        f"{where}: '{a}' is not of type {_type_words(p)} required by parameter {p.name} of '{action.name}'",
                        step.span,
                    )
                    bad = True
            if bad:
                self._stopped(i)
                return
            binding = {key(p.name): key(a) for p, a in zip(action.parameters, step.args, strict=True)}
            try:
                ok = world.holds(action.precondition, state, binding)
            except Unbound as e:
                self.error("H905", f"{where}: the precondition of '{action.name}' uses {e.var}, which is not a parameter", step.span)
                self._stopped(i)
                return
            if not ok:
                parts = world.failing_parts(action.precondition, state, binding)
                self.error(
                    "H905",
                    f"{where} is not executable: precondition {', '.join(parts)} of '{action.name}' is false",
                    step.span,
                    related=self._decl(action.span, f"action '{action.name}' declared here"),
                )
                self._stopped(i)
                return
            state = world.apply(action.effect, state, binding)
            self.states.append(state)
        goal = self.problem.goal
        if goal is not None:
            try:
                reached = world.holds(goal, state, {})
                parts = [] if reached else world.failing_parts(goal, state, {})
            except Unbound as e:
                reached, parts = False, [f"a goal using the unbound variable {e.var}"]
            if not reached:
                last = self.plan.steps[-1] if self.plan.steps else None
                related = (Related(last.span, "the last step") ,) if last is not None and last.span else ()
                self.error(
                    "H906",
                    f"the plan does not reach the goal: {', '.join(parts)} false after the last step",
                    goal.span or (last.span if last else None),
                    related=related,
                )

    def _stopped(self, i: int) -> None:
        rest = len(self.plan.steps) - i - 1
        what = f"the {rest} later step(s), " if rest else ""
        self.diags.append(
            codes.make(
                "H923",
                f"simulation stopped at step {self.plan.steps[i].id}; {what}the goal and method "
                "preconditions after it were not checked",
                self.plan.steps[i].span,
                context=_CONTEXT,
            )
        )

    @staticmethod
    def _decl(span: Span | None, message: str) -> tuple[Related, ...]:
        return (Related(span, message),) if span is not None else ()

    # ------------------------------------------------------------------ hierarchy

    def hierarchy(self) -> None:
        plan = self.plan
        if not plan.roots and not plan.decompositions:
            htn = self.problem.htn
            if htn is not None and htn.network.subtasks and not plan.steps:
                # an empty plan refines a non-empty initial network only through decompositions
                # (PANDA's verifier checks no empty plan at all: "No plan provided")
                self.error(
                    "H919",
                    f"the plan is empty, but the initial task network has {len(htn.network.subtasks)} task(s) "
                    "and no decomposition refines them",
                    plan.span or self._root_span(),
                )
                return
            if htn is not None and htn.network.subtasks:
                self.diags.append(
                    codes.make(
                        "H907",
                        "the plan has no decomposition; executability and the goal were checked, "
                        "the refinement of the initial task network was not",
                        plan.span,
                        context=_CONTEXT,
                    )
                )
            return
        # ids
        for pos, step in enumerate(plan.steps):
            self._define(_Node(step.id, step, pos))
        for d in plan.decompositions:
            self._define(_Node(d.id, d))
        if not plan.roots:
            first = plan.decompositions[0]
            self.error("H922", "the plan has decomposition lines but no 'root' line", first.span)
            return
        roots = list(plan.roots)
        # a single PANDA-style artificial top task stands for the initial network
        top_id: int | None = None
        if len(roots) == 1 and roots[0] in self.nodes:
            top = self.nodes[roots[0]]
            if isinstance(top.line, Decomposition) and key(top.name) == "__top":
                top_id = top.id
                roots = list(top.line.children)
        root_span = self._root_span()
        # references: each id exactly once
        refs: dict[int, int] = {}
        owner: dict[int, int | None] = {}
        for r in roots:
            self._reference(r, None, root_span, refs, owner)
        for d in plan.decompositions:
            if self.nodes.get(d.id) is None or self.nodes[d.id].line is not d or d.id == top_id:
                continue
            for c in d.children:
                if c == d.id:
                    self.error("H918", f"task {d.id} lists itself as a subtask", d.span)
                    continue
                self._reference(c, d.id, d.span, refs, owner)
        # reached from the roots
        reached: set[int] = set()
        todo = [r for r in roots if r in self.nodes]
        while todo:
            i = todo.pop()
            if i in reached:
                continue
            reached.add(i)
            line = self.nodes[i].line
            if isinstance(line, Decomposition):
                todo.extend(c for c in line.children if c in self.nodes and owner.get(c) == i)
        for i, node in sorted(self.nodes.items(), key=lambda kv: kv[1].pos if kv[1].primitive else 10**9 + kv[0]):
            if i in reached or i in roots or i == top_id:
                continue
            if self._on_cycle(i, owner):
                self.error("H918", f"{node.describe()} is (indirectly) its own subtask", node.span)
            elif self.insertion and node.primitive and i not in refs:
                self.diags.append(
                    codes.make(
                        "H930",
                        f"{node.describe()} is an inserted action: no root task refines into it",
                        node.span,
                        context=_CONTEXT,
                    )
                )
            else:
                self.error(
                    "H917",
                    f"{node.describe()} is not part of the decomposition: no root task refines into it",
                    node.span,
                )
        # method applications
        applied: dict[int, _Applied] = {}
        for d in plan.decompositions:
            line_node = self.nodes.get(d.id)
            if line_node is None or line_node.line is not d or d.id == top_id:
                continue
            applied[d.id] = self._check_application(line_node, d)
        top_app = self._check_roots(roots, root_span)
        self._preconditions(top_app, applied)

    def _define(self, node: _Node) -> None:
        old = self.nodes.get(node.id)
        if old is not None:
            self.error(
                "H908",
                f"id {node.id} is defined twice: by {old.describe()} and by {node.describe()}",
                node.span,
                related=self._decl(old.span, "first defined here") if old.span else (),
            )
            return
        self.nodes[node.id] = node

    def _reference(
        self,
        child: int,
        parent: int | None,
        span: Span | None,
        refs: dict[int, int],
        owner: dict[int, int | None],
    ) -> None:
        where = "the root line" if parent is None else f"task {parent}"
        if child not in self.nodes:
            self.error("H909", f"{where} refers to id {child}, which no line of the plan defines", span)
            return
        refs[child] = refs.get(child, 0) + 1
        if refs[child] == 1:
            owner[child] = parent
            return
        first = owner[child]
        first_words = "the root line" if first is None else f"task {first}"
        self.error(
            "H916",
            f"id {child} is used again by {where} (already a subtask of {first_words}); each task is refined exactly once",
            span,
        )

    @staticmethod
    def _on_cycle(i: int, owner: dict[int, int | None]) -> bool:
        seen: set[int] = set()
        cur: int | None = i
        while cur is not None and cur not in seen:
            seen.add(cur)
            cur = owner.get(cur)
            if cur == i:
                return True
        return False

    def _children_of(self, d: Decomposition) -> tuple[int, ...]:
        return tuple(c for c in d.children if c in self.nodes and c != d.id)

    def _check_application(self, node: _Node, d: Decomposition) -> _Applied:
        children = self._children_of(d)
        fail = _Applied(node, None, TaskNetwork(), (), {}, children=children)
        domain = self.domain
        task = self._tasks.get(key(d.task))
        if task is None:
            if key(d.task) in self._actions:
                self.error("H911", f"{node.describe()}: '{d.task}' is a primitive action; only compound tasks are decomposed", d.span)
            else:
                self.error("H911", f"{node.describe()}: the domain has no compound task '{d.task}'", d.span)
            return fail
        method = self._methods.get(key(d.method))
        if method is None:
            names = [m.name for m in domain.methods_for(task)]
            hint = f"methods of '{task.name}': {', '.join(names)}" if names else None
            self.error("H910", f"{node.describe()}: the domain has no method '{d.method}'", d.span, hint=hint)
            return fail
        related = self._decl(method.span, f"method '{method.name}' declared here")
        if key(method.task) != key(task.name):
            self.error(
                "H912",
                f"{node.describe()}: method '{method.name}' decomposes '{method.task}', not '{task.name}'",
                d.span,
                related=related,
            )
            return fail
        if len(d.args) != len(method.task_args):
            self.error(
                "H913",
                f"{node.describe()}: method '{method.name}' decomposes '{method.task}' with "
                f"{len(method.task_args)} argument(s), the line gives {len(d.args)}",
                d.span,
                related=related,
            )
            return fail
        bad = False
        for a in d.args:
            if not self.world.is_object(a):
                self.error("H903", f"{node.describe()}: '{a}' is no object of the problem and no constant of the domain", d.span)
                bad = True
        if bad:
            return fail
        for p, a in zip(task.parameters, d.args, strict=False):
            if not self.world.has_type(a, p.type):
                self.error(
                    "H914",
                    f"{node.describe()}: '{a}' is not of type {_type_words(p)} required by parameter {p.name} of task '{task.name}'",
                    d.span,
                )
                bad = True
        binding: dict[str, str] = {}
        for t, a in zip(method.task_args, d.args, strict=True):
            if not _unify(t, key(a), binding):
                if isinstance(t, Var):
                    prev = self.world.spelling(binding[key(t.name)])
                    why = f"{t.name} would be both '{prev}' and '{a}'"
                else:
                    why = f"the head has the constant '{t.name}' where the line has '{a}'"
                self.error(
                    "H913",
                    f"{node.describe()} does not fit the head ({' '.join([method.task, *map(str, method.task_args)])}) of method '{method.name}': {why}",
                    d.span,
                    related=related,
                )
                return fail
        if bad:
            return fail
        app = _Applied(node, method, method.network, method.parameters, binding, children=children)
        self._match(app, f"{node.describe()} with method '{method.name}'", d.span, related)
        if app.assignment:
            self._check_constraints(app, f"{node.describe()} with method '{method.name}'", d.span, related)
            for p in method.parameters:
                v = app.binding.get(key(p.name))
                if v is not None and not self.world.has_type(v, p.type):
                    self.error(
                        "H914",
                        f"{node.describe()}: method '{method.name}' binds {p.name} to '{self.world.spelling(v)}', "
                        f"which is not of type {_type_words(p)}",
                        d.span,
                        related=related,
                    )
        return app

    def _check_roots(self, roots: list[int], span: Span | None) -> _Applied:
        known = tuple(r for r in roots if r in self.nodes)
        htn = self.problem.htn
        if htn is None:
            self.error("H919", "the plan has a 'root' line but the problem has no initial task network (:htn)", span)
            return _Applied(None, None, TaskNetwork(), (), {}, children=known)
        app = _Applied(None, None, htn.network, htn.parameters, {}, children=known)
        self._match(app, "the root line (initial task network)", span, (), code="H919")
        if app.assignment:
            self._check_constraints(app, "the root line", span, ())
        return app

    def _check_constraints(self, app: _Applied, what: str, span: Span | None, related: tuple[Related, ...]) -> None:
        """A network's ``:constraints``: state-independent conditions on its variables."""
        f = app.network.constraints
        if f is None:
            return
        free = tuple(
            p for p in app.params if key(p.name) not in app.binding and key(p.name) in _formula_vars(f, set())
        )
        if self._constraint(Exists(free, f) if free else f, app.binding):
            return
        self.error(
            "H924",
            f"{what}: the constraints {self.world.render(f, app.binding)} do not hold",
            span,
            related=related,
        )

    def _constraint(self, f: Formula, binding: dict[str, str]) -> bool:
        world = self.world
        try:
            if isinstance(f, Atom) and key(f.predicate) in ("sortof", "typeof", "type-of") and len(f.args) == 2:
                return world.has_type(world.spelling(world.value(f.args[0], binding)), f.args[1].name)
            if isinstance(f, And):
                return all(self._constraint(a, binding) for a in f.args)
            if isinstance(f, Or):
                return any(self._constraint(a, binding) for a in f.args)
            if isinstance(f, Not):
                return not self._constraint(f.arg, binding)
            if isinstance(f, Exists):
                return any(self._constraint(f.body, b) for b in world.assignments(f.parameters, binding))
            if isinstance(f, Forall):
                return all(self._constraint(f.body, b) for b in world.assignments(f.parameters, binding))
            # equality and anything else: as a formula on the initial state
            return world.holds(f, self.states[0], binding)
        except Unbound:
            return False

    # ------------------------------------------------------------------ matching

    def _first_pos(self, i: int) -> int | None:
        if i not in self._first:
            self._span_of(i)
        return self._first[i]

    def _last_pos(self, i: int) -> int | None:
        if i not in self._last:
            self._span_of(i)
        return self._last[i]

    def _span_of(self, root: int) -> None:
        """First and last primitive position below ``root`` (iterative post-order; ids on the
        current path are skipped, so decomposition cycles terminate)."""
        todo: list[tuple[int, bool]] = [(root, False)]
        on_path: set[int] = set()
        while todo:
            i, expanded = todo.pop()
            node = self.nodes[i]
            if isinstance(node.line, PlanStep):
                self._first[i] = self._last[i] = node.pos
                continue
            children = [c for c in self._children_of(node.line) if c not in on_path]
            if not expanded:
                if i in self._first:
                    continue
                on_path.add(i)
                todo.append((i, True))
                todo.extend((c, False) for c in children if c not in self._first)
                continue
            on_path.discard(i)
            firsts = [f for c in children if (f := self._first.get(c)) is not None]
            lasts = [la for c in children if (la := self._last.get(c)) is not None]
            self._first[i] = min(firsts) if firsts else None
            self._last[i] = max(lasts) if lasts else None

    def _candidates(self, sub: Subtask, child: int) -> bool:
        node = self.nodes[child]
        if key(sub.task) != key(node.name) or len(sub.args) != len(node.args):
            return False
        return node.primitive == (key(sub.task) in self._actions)

    def _matchings(self, app: _Applied) -> Iterator[tuple[dict[int, int], dict[str, str]]]:
        subs = app.network.subtasks
        children = app.children

        def rec(i: int, used: frozenset[int], binding: dict[str, str], assign: dict[int, int]) -> Iterator[tuple[dict[int, int], dict[str, str]]]:
            if i == len(subs):
                yield dict(assign), dict(binding)
                return
            sub = subs[i]
            # the child in the same position first, so the natural order is tried first
            order = sorted(range(len(children)), key=lambda j: (j != i, j))
            for j in order:
                c = children[j]
                if c in used or not self._candidates(sub, c):
                    continue
                b = dict(binding)
                if all(_unify(t, key(a), b) for t, a in zip(sub.args, self.nodes[c].args, strict=True)):
                    assign[i] = c
                    yield from rec(i + 1, used | {c}, b, assign)
                    del assign[i]

        yield from rec(0, frozenset(), dict(app.binding), {})

    def _ordering_violation(self, app: _Applied, assign: dict[int, int]) -> tuple[int, int] | None:
        pairs, _ = self._closure_of(app.network)
        for a, b in sorted(pairs):
            la, fb = self._last_pos(assign[a]), self._first_pos(assign[b])
            if la is not None and fb is not None and la >= fb:
                return a, b
        return None

    def _match(
        self, app: _Applied, what: str, span: Span | None, related: tuple[Related, ...], code: str = "H915"
    ) -> None:
        subs = app.network.subtasks
        children = app.children
        if len(subs) != len(children):
            self.error(
                code,
                f"{what}: {len(subs)} subtask(s) {_list_subtasks(subs)} but {len(children)} child id(s) "
                f"{_list_ids(children)}",
                span,
                related=related,
            )
            return
        first_found: tuple[dict[int, int], dict[str, str]] | None = None
        first_ordered: tuple[dict[int, int], dict[str, str]] | None = None
        for n, (assign, binding) in enumerate(self._matchings(app)):
            if first_found is None:
                first_found = (assign, binding)
            if self._ordering_violation(app, assign) is None:
                # Children are matched to subtasks by task, arguments and ordering, as PANDA's
                # verifier does, never by position: two same-named subtasks listed in the other
                # order bind the method's variables differently, and only the matching under
                # which the method's precondition can hold is the plan's (issue 12).
                if self._precondition_possible(app, binding):
                    app.assignment, app.binding = assign, binding
                    return
                if first_ordered is None:
                    first_ordered = (assign, binding)
            if n + 1 >= _MAX_MATCHINGS:
                break
        if first_ordered is not None:
            app.assignment, app.binding = first_ordered
            return
        if first_found is None:
            self.error(code, f"{what}: {self._unmatched_reason(app)}", span, related=related)
            return
        assign, binding = first_found
        app.assignment, app.binding = assign, binding
        violation = self._ordering_violation(app, assign)
        assert violation is not None
        a, b = violation
        na, nb = self.nodes[assign[a]], self.nodes[assign[b]]
        la, fb = self._last_pos(na.id), self._first_pos(nb.id)
        assert la is not None and fb is not None
        sa, sb = self.plan.steps[la], self.plan.steps[fb]
        wa = na.describe() if na.primitive else f"step {sa.id} (below {na.describe()})"
        wb = nb.describe() if nb.primitive else f"step {sb.id} (below {nb.describe()})"
        self.error(
            "H920",
            f"{what}: subtask {_sub_words(subs[a], a)} must come before {_sub_words(subs[b], b)}, "
            f"but {wa} is not before {wb}",
            span,
            related=related,
        )

    def _precondition_possible(self, app: _Applied, binding: dict[str, str]) -> bool:
        """Whether the method's precondition, under ``binding``, holds in some simulated state up
        to the node's first primitive step (the latest point it may be checked); scanned from
        that point backwards, where it usually holds.  True when it cannot be told."""
        method, node = app.method, app.node
        if method is None or node is None:
            return True
        pre = method.precondition
        if pre is None or (isinstance(pre, And) and not pre.args):
            return True
        known = len(self.states) - 1
        first = self._first_pos(node.id)
        top = known if first is None else min(first, known)
        free = sorted(
            (p for p in method.parameters if key(p.name) not in binding and key(p.name) in _formula_vars(pre, set())),
            key=lambda p: p.name,
        )
        formula: Formula = Exists(tuple(free), pre) if free else pre
        for i in range(top, -1, -1):
            try:
                if self.world.holds(formula, self.states[i], binding):
                    return True
            except Unbound:
                return True
        return first is not None and first > known  # not simulated that far: cannot be told

    def _unmatched_reason(self, app: _Applied) -> str:
        subs = app.network.subtasks
        for i, sub in enumerate(subs):
            if not any(self._candidates(sub, c) for c in app.children):
                return (
                    f"subtask {_sub_words(sub, i)} is matched by no child "
                    f"(children: {', '.join(self.nodes[c].describe() for c in app.children) or 'none'})"
                )
        for c in app.children:
            if not any(self._candidates(sub, c) for sub in subs):
                return f"child {self.nodes[c].describe()} matches no subtask {_list_subtasks(subs)}"
        # names fit, arguments do not: say which subtask cannot be bound consistently
        for i, sub in enumerate(subs):
            ok = False
            for c in app.children:
                b = dict(app.binding)
                if self._candidates(sub, c) and all(_unify(t, key(a), b) for t, a in zip(sub.args, self.nodes[c].args, strict=True)):
                    ok = True
                    break
            if not ok:
                bound = ", ".join(
                    f"{t.name}={self.world.spelling(app.binding[key(t.name)])}"
                    for t in sub.args
                    if isinstance(t, Var) and key(t.name) in app.binding
                )
                return (
                    f"no child has the arguments of subtask {_sub_words(sub, i)}"
                    + (f" with {bound}" if bound else "")
                )
        conflict = self._first_conflict(app)
        if conflict:
            return conflict
        return "the children's arguments cannot be bound consistently to the subtasks' variables"

    def _first_conflict(self, app: _Applied) -> str | None:
        """With the children taken in the order of the subtasks they can match, the first
        argument that contradicts an earlier binding, in words."""
        subs = app.network.subtasks
        binding = dict(app.binding)
        source: dict[str, str] = {k: "the task's arguments" for k in binding}
        used: set[int] = set()
        for i, sub in enumerate(subs):
            child = next((c for c in app.children if c not in used and self._candidates(sub, c)), None)
            if child is None:
                return None
            used.add(child)
            for t, a in zip(sub.args, self.nodes[child].args, strict=True):
                if isinstance(t, Var):
                    k = key(t.name)
                    if k in binding and binding[k] != key(a):
                        return (
                            f"{self.nodes[child].describe()} would bind {t.name} of subtask {_sub_words(sub, i)} to '{a}', "
                            f"but {t.name} is '{self.world.spelling(binding[k])}' from {source[k]}"
                        )
                    if k not in binding:
                        binding[k] = key(a)
                        source[k] = self.nodes[child].describe()
                elif key(t.name) != key(a):
                    return f"{self.nodes[child].describe()} has '{a}' where subtask {_sub_words(sub, i)} has the constant '{t.name}'"
        return None

    # ------------------------------------------------------------------ method preconditions

    def _preconditions(self, top: _Applied, applied: dict[int, _Applied]) -> None:
        """Walk the decomposition top down (a trampoline over generators: trees of recursive
        domains are deeper than Python's recursion limit)."""
        n = len(self.plan.steps)
        # the ids on the current path, one set for the whole walk: a frozenset per frame (the
        # path so far plus the child) made a chain of 25,000 decompositions cost memory
        # quadratic in its depth — gigabytes (AssemblyHierarchical depth 5)
        path: set[int] = set()
        frames: list[Generator[_Call, int, int]] = [self._visit(top, applied, 0, 0, n, path)]
        result = 0
        sending: int | None = None
        while frames:
            try:
                call = frames[-1].send(sending) if sending is not None else next(frames[-1])
            except StopIteration as stop:
                frames.pop()
                result = int(stop.value)
                sending = result
                continue
            sending = None
            frames.append(self._visit(*call))
        del result

    def _ordered_children(self, app: _Applied) -> list[tuple[int, set[int], set[int]]]:
        """Children ids with the sets of sibling ids ordered before and after each, in an order
        consistent with the network's orderings."""
        if not app.assignment:
            return [(c, set(), set()) for c in app.children]
        pairs, _ = self._closure_of(app.network)
        idx = sorted(app.assignment)
        before = {i: {app.assignment[a] for a, b in pairs if b == i} for i in idx}
        after = {i: {app.assignment[b] for a, b in pairs if a == i} for i in idx}
        # a topological order of the subtasks (ties: subtask order); cycles fall back to order
        remaining = list(idx)
        order: list[int] = []
        done: set[int] = set()
        while remaining:
            pick = next(
                (i for i in remaining if all(a in done for a, b in pairs if b == i)),
                remaining[0],
            )
            remaining.remove(pick)
            done.add(pick)
            order.append(pick)
        return [(app.assignment[i], before[i], after[i]) for i in order]

    def _visit(
        self,
        app: _Applied,
        applied: dict[int, _Applied],
        lb: int,
        lo: int,
        hi: int,
        stack: set[int],
    ) -> Generator[_Call, int, int]:
        """Check the method precondition of ``app`` and its subtree; returns the latest
        precondition point chosen in the subtree (a lower bound for ordered successors)."""
        chosen = max(lb, lo)
        node = app.node
        if node is not None and app.method is not None:
            first = self._first_pos(node.id)
            upper = min(hi, first) if first is not None else hi
            chosen = self._method_point(app, max(lb, lo), upper)
        latest = chosen
        finished: dict[int, int] = {}
        for child, before, after in self._ordered_children(app):
            if child in stack:
                continue
            c_lo = lo
            c_lb = chosen
            for b in before:
                la = self._last_pos(b)
                if la is not None:
                    c_lo = max(c_lo, la + 1)
                c_lb = max(c_lb, finished.get(b, 0))
            c_hi = hi
            for a in after:
                fa = self._first_pos(a)
                if fa is not None:
                    c_hi = min(c_hi, fa)
            cn = self.nodes[child]
            sub = applied.get(child)
            if cn.primitive:
                got = cn.pos + 1
            elif sub is None:
                got = c_lb
            else:
                # the walk is depth first, so ``stack`` holds exactly the ids from the root to
                # here while the child's subtree is walked
                stack.add(child)
                got = yield (sub, applied, c_lb, c_lo, c_hi, stack)
                stack.discard(child)
            finished[child] = got
            latest = max(latest, got)
        return latest

    def _method_point(self, app: _Applied, lo: int, hi: int) -> int:
        """The earliest state index in [lo, hi] where the method's precondition holds."""
        method = app.method
        node = app.node
        assert method is not None and node is not None
        pre = method.precondition
        if pre is None or (isinstance(pre, And) and not pre.args):
            return lo
        known = len(self.states) - 1
        if lo > known:
            return lo  # the simulation stopped before this point (reported as H923)
        if lo > hi:
            # only when an ordering is violated, which is reported as H920 already
            return lo
        free = sorted(
            (p for p in method.parameters if key(p.name) not in app.binding and key(p.name) in _formula_vars(pre, set())),
            key=lambda p: p.name,
        )
        formula: Formula = Exists(tuple(free), pre) if free else pre
        top = min(hi, known)
        for i in range(lo, top + 1):
            try:
                if self.world.holds(formula, self.states[i], app.binding):
                    return i
            except Unbound:
                break
        if hi > known:
            return lo  # it may hold in a state that was not simulated
        related = self._decl(pre.span or method.span, f"precondition of method '{method.name}'")
        if lo == hi:
            where = f"the state {self._where(lo)}"
        else:
            where = f"any state from {self._where(lo)} to {self._where(hi)}"
        try:
            parts = self.world.failing_parts(pre, self.states[min(hi, known)], app.binding) if not free else [self.world.render(formula, app.binding)]
        except Unbound:
            parts = [self.world.render(formula, app.binding)]
        self.error(
            "H921",
            f"{node.describe()}: the precondition of method '{method.name}' does not hold in {where}"
            + (f"; false: {', '.join(parts)}" if parts else ""),
            node.span,
            related=related,
        )
        return lo

    # ------------------------------------------------------------------ run

    def run(self) -> Report:
        self.simulate()
        self.hierarchy()
        sources = dict(self.sources)
        # snippets for findings located in the domain or problem file (e.g. an unreached goal)
        for d in self.diags:
            f = d.span.file if d.span is not None else None
            if f is not None and f not in sources and os.path.isfile(f):
                with contextlib.suppress(OSError):
                    sources[f] = Source.from_path(f)
        return Report(self.diags, sources)


def _unify(t: Term, value: str, binding: dict[str, str]) -> bool:
    if isinstance(t, Var):
        k = key(t.name)
        old = binding.get(k)
        if old is None:
            binding[k] = value
            return True
        return old == value
    return key(t.name) == value


def _type_words(p: Parameter) -> str:
    from ..ast import type_names

    names = type_names(p.type)
    return names[0] if len(names) == 1 else "(either " + " ".join(names) + ")"


def _sub_words(sub: Subtask, i: int) -> str:
    text = "(" + " ".join([sub.task, *map(str, sub.args)]) + ")"
    return f"{sub.id} {text}" if sub.id else f"#{i + 1} {text}"


def _list_subtasks(subs: tuple[Subtask, ...]) -> str:
    if not subs:
        return "(none)"
    return "[" + ", ".join(_sub_words(s, i) for i, s in enumerate(subs)) + "]"


def _list_ids(ids: tuple[int, ...]) -> str:
    return "[" + ", ".join(map(str, ids)) + "]" if ids else "(none)"


def verify(
    domain: Domain | str | os.PathLike[str],
    problem: Problem | str | os.PathLike[str],
    plan: Plan | str | os.PathLike[str],
    *,
    insertion: bool = False,
) -> Report:
    """Check a plan against a domain and problem, independently of the planner.

    ``plan`` is a :class:`hddl.Plan`, a path to a plan file, or plan text in the IPC 2020 format;
    ``domain`` and ``problem`` are ASTs, paths or text (their syntax errors are returned as the
    report, never raised).
    The report is ``ok`` when the primitive steps are executable from the initial state, reach the
    problem's ``:goal`` and -- when the plan has a decomposition section -- refine the initial task
    network (methods fit their tasks, each id refined exactly once, orderings and method
    preconditions hold).  Without a decomposition only executability and the goal are checked and
    an info (H907) says so.  Every failure is located at the plan line it concerns.

    ``insertion=True`` checks a task-insertion plan (``hddl.plan(..., insertion=True)``):
    primitive steps that no decomposition line lists are inserted actions, reported as info
    H930 instead of error H917; they must still be executable, and orderings and method
    preconditions are checked over all steps, inserted ones included.

    >>> import hddl
    >>> d = hddl.parse_domain('''(define (domain d) (:predicates (p))
    ...   (:task t :parameters ()) (:method m :parameters () :task (t) :subtasks (a))
    ...   (:action a :parameters () :precondition (not (p)) :effect (p)))''')
    >>> pr = hddl.parse_problem('''(define (problem q) (:domain d)
    ...   (:htn :subtasks (t)) (:init) (:goal (p)))''')
    >>> verify(d, pr, "==>\\n0 a\\nroot 1\\n1 t -> m 0\\n<==").ok
    True
    >>> [x.code for x in verify(d, pr, "==>\\n0 a\\n1 a\\n<==").errors]
    ['H905']
    """
    if not isinstance(domain, Domain) or not isinstance(problem, Problem):
        from ..diagnostics import ParseError
        from ..parsing import parse_domain, parse_problem

        try:
            domain = domain if isinstance(domain, Domain) else parse_domain(domain)
            problem = problem if isinstance(problem, Problem) else parse_problem(problem)
        except ParseError as e:
            return e.report
        except OSError as e:
            return Report([codes.make("H900", f"cannot read {e.filename}: {e.strerror}")])
    parsed, report = _load_plan(plan)
    if parsed is None:
        return report
    return _Checker(domain, problem, parsed, report, insertion).run()
