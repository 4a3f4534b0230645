"""Explaining an observed action sequence: is it a refinement of the hierarchy?

``explain(domain, problem, actions)`` decides whether the primitive ``actions`` (a
demonstration's trace) are exactly the primitive steps of some refinement of the problem's
initial task network -- or, with only an initial state (a problem without ``:htn``), of a
sequence of instances of the domain's root tasks (:func:`hddl.root_tasks`) -- and returns the
decomposition, which :func:`hddl.verify` accepts.

This is HTN plan verification by planning (Höller, Behnke, Bercher & Biundo 2018): progression
search over the ground model in which every primitive step of the network must be the next
observed action.  The observation fixes the states (the i-th state is the one after the first i
observed actions), so a node is just (i, network) and the space is small.  Two sound prunings
make the search cheap, in the spirit of the parsing-based verifiers (Barták et al. 2018-2020),
which only build what can derive the observed sequence:

* the least number of visible actions the network still has to produce (the ``min_actions``
  heuristic) may not exceed the observed actions left;
* the next observed action must be in the *first set* of the network: the visible actions
  some refinement of its leading tasks can start with (a fixpoint over the methods, as FIRST
  sets of a grammar; tasks that can refine into no visible action let the next ones show
  through).

When no refinement exists, the search reports the longest prefix that some refinement starts
with, the first action after it, and -- for every way the hierarchy got that far -- the method
that could not continue and what it expected instead.

Grounding keeps every reachable action (:mod:`.augment`), so a method is not pruned just because
the hierarchy alone could not make its actions applicable: a demonstration that hands an item
over with an action no method uses gets "expected (pick-up bob dish1) from m-serve, got
(drop-off alex t1 dish1)" rather than an empty model.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from .. import ast, codes
from ..ast import Plan, PlanStep, key
from ..diagnostics import Diagnostic, ParseError, Report
from ..runtime import paused_gc
from .augment import ROOT, finish_plan, ground_with_all_actions, with_root
from .grounding import GroundError, GroundModel, GroundTimeout
from .heuristic import min_actions
from .search import _PO, INF, Op, _method_order, _PONet

__all__ = ["Blocked", "ExplainResult", "ExplainStatus", "explain"]

#: the wrapper task of root mode: any sequence of root-task instances
WRAPPER = "__explain_roots"
#: expansions spent, at most, on saying what the hierarchy expected where it got stuck
DIAGNOSTIC_NODES = 1_000
#: nodes at the longest prefix whose next tasks are reported
BEST_NODES = 256
#: expansions spent, at most, on the longest explained prefix once the sequence is unexplained
PREFIX_NODES = 5_000

ActionsInput = Plan | str | os.PathLike[str] | Sequence[tuple[str, Sequence[str]]] | Sequence[str]


_HELPERS = (ROOT, WRAPPER, "__top")


class ExplainStatus(str, enum.Enum):
    #: the actions are a refinement; ``plan`` holds the decomposition
    EXPLAINED = "explained"
    #: proven: no refinement produces exactly these actions
    NOT_EXPLAINED = "not-explained"
    #: the node budget or the time ran out before a decision
    TIMEOUT = "timeout"
    #: the input cannot be explained on (unreadable, an unknown action, a grounding error)
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class Blocked:
    """One way the hierarchy reached the longest explained prefix and could not go on:
    ``method`` refining ``task`` (both ground, as written in HDDL) needed ``expected`` next --
    an action, or ``"precondition of METHOD"`` when a method's precondition was false."""

    task: str
    method: str
    expected: str

    def __str__(self) -> str:
        if self.method == "(no method)":
            return f"{self.task} expected {self.expected}"
        if self.expected.startswith("precondition of "):
            return f"{self.method} of {self.task} could not start: its precondition is false"
        return f"{self.method} of {self.task} expected {self.expected}"


@dataclass(slots=True)
class ExplainResult:
    """The outcome of :func:`explain`.

    ``prefix`` is the number of observed actions some refinement starts with (all of them when
    explained); ``unexplained`` the first action after that prefix (``None`` when the whole
    sequence is a prefix but no refinement ends there, or when explained); ``blocked`` says what
    the hierarchy expected instead.  ``problem`` is the problem the ``plan`` refines: the one
    given, or in root mode the given initial state with the root-task instances found as its
    ``:htn`` (so ``hddl.verify(domain, result.problem, result.plan)`` checks the explanation).
    """

    status: ExplainStatus
    message: str = ""
    plan: Plan | None = None
    problem: ast.Problem | None = None
    prefix: int = 0
    length: int = 0
    unexplained: tuple[str, tuple[str, ...]] | None = None
    blocked: tuple[Blocked, ...] = ()
    #: the root-task instances of the explanation, in order (root mode and network mode alike)
    roots: tuple[str, ...] = ()
    nodes: int = 0
    time: float = 0.0
    #: H931 / H932 / H933 / H934, located at the observed step when the actions came from a file
    diagnostics: list[Diagnostic] = field(default_factory=list)

    @property
    def explained(self) -> bool:
        return self.status is ExplainStatus.EXPLAINED

    def report(self) -> Report:
        return Report(list(self.diagnostics))


def _load(obj: ast.Domain | ast.Problem | str | os.PathLike[str], kind: str) -> ast.Domain | ast.Problem:
    if isinstance(obj, (ast.Domain, ast.Problem)):
        return obj
    from ..parsing import parse_domain, parse_problem

    return parse_domain(obj) if kind == "domain" else parse_problem(obj)


def _state_problem(state: Mapping[str, object], domain: ast.Domain) -> ast.Problem:
    """A problem without ``:htn`` from a demonstration's state: ``objects`` (name -> type) and
    ``initial_state`` (or ``init``): atoms written ``"(on C A)"``, as in ``trace.json``."""
    objects = state.get("objects", {})
    atoms = state.get("initial_state", state.get("init", ()))
    if not isinstance(objects, Mapping) or isinstance(atoms, (str, bytes)) or not isinstance(atoms, Iterable):
        raise ValueError(
            "an initial state is a mapping with 'objects' (name -> type) and 'initial_state' "
            "(atoms like \"(on C A)\")"
        )
    params = tuple(ast.Parameter(str(n), str(t) if t else None) for n, t in objects.items())
    init: list[ast.Atom | ast.NumericAssign] = []
    for a in atoms:
        words = str(a).strip().strip("()").split()
        if not words:
            raise ValueError(f"empty atom {a!r} in the initial state")
        init.append(ast.Atom(words[0], tuple(ast.Const(w) for w in words[1:])))
    name = str(state.get("problem", "demonstration"))
    return ast.Problem(name=name, domain=domain.name, objects=params, init=tuple(init))


def _read_actions(actions: ActionsInput) -> tuple[list[PlanStep], list[Diagnostic]]:
    """The observed steps (with spans when read from plan text) and the reader's errors."""
    if isinstance(actions, Plan):
        return list(actions.steps), []
    if isinstance(actions, (str, os.PathLike)):
        from ..parsing.plan import load_plan

        plan, report = load_plan(actions)
        errors = [d for d in report.diagnostics if d.severity.value == "error"]
        if plan is None or errors:
            return [], errors or list(report.diagnostics)
        return list(plan.steps), []
    steps: list[PlanStep] = []
    for i, a in enumerate(actions):
        if isinstance(a, str):
            words = a.strip().strip("()").split()
            if not words:
                return [], [codes.make("H934", f"observed action {i} is empty")]
            steps.append(PlanStep(i, words[0], tuple(words[1:])))
        else:
            name, args = a
            steps.append(PlanStep(i, str(name), tuple(str(x) for x in args)))
    return steps, []


def _root_problem(
    domain: ast.Domain, problem: ast.Problem, roots: str, interleave: bool
) -> tuple[ast.Domain, ast.Problem]:
    """Domain and problem whose initial network is any sequence of root-task instances."""
    from ..roots import root_tasks

    methods = [
        ast.Method(name=f"{WRAPPER}_done", parameters=(), task=WRAPPER, task_args=(), network=ast.TaskNetwork(ordered=True))
    ]
    for t in root_tasks(domain, roots):
        params = tuple(ast.Parameter(f"?{WRAPPER}{j}", p.type) for j, p in enumerate(t.parameters))
        subs = (
            ast.Subtask(t.name, tuple(ast.Var(p.name) for p in params), id="r"),
            ast.Subtask(WRAPPER, (), id="w"),
        )
        network = ast.TaskNetwork(subs, ordered=True) if not interleave else ast.TaskNetwork(subs)
        methods.append(
            ast.Method(name=f"{WRAPPER}_{t.name}", parameters=params, task=WRAPPER, task_args=(), network=network)
        )
    return with_root(domain, problem, (ast.Task(WRAPPER),), methods, WRAPPER)


def explain(
    domain: ast.Domain | str | os.PathLike[str],
    problem_or_initial_state: ast.Problem | str | os.PathLike[str] | Mapping[str, object],
    actions: ActionsInput,
    *,
    roots: str = "auto",
    use_network: bool = True,
    interleave: bool = False,
    goal: bool | None = None,
    max_nodes: int = 200_000,
    timeout: float | None = 60.0,
) -> ExplainResult:
    """Is ``actions`` a refinement of the problem's initial task network (or, for a problem
    without ``:htn`` or with ``use_network=False``, of a sequence of root-task instances)?

    ``problem_or_initial_state``: a problem (AST, text or path), or a demonstration's state as
    ``trace.json`` has it: a mapping with ``objects`` (name -> type) and ``initial_state``
    (atoms like ``"(on C A)"``).
    ``actions``: a :class:`hddl.Plan` (its primitive steps; a decomposition is ignored), plan
    text or a plan file in the IPC 2020 format, ``(name, args)`` pairs, or strings like
    ``"(pick-up bob dish)"``.  ``roots`` chooses the root tasks (:func:`hddl.root_tasks`);
    in root mode the instances run one after the other, or interleaved with
    ``interleave=True`` (their arguments are free: any objects of the right types).  ``goal``:
    whether the final state must satisfy the problem's ``:goal`` (default: when the problem's
    network is used).  ``max_nodes`` bounds the search expansions, ``timeout`` its seconds
    (``None``: no deadline, so that the verdict is the same on every machine and under any load).
    Never raises for bad input: ERROR with a message and a diagnostic.

    >>> import hddl
    >>> d = hddl.parse_domain('''(define (domain d) (:predicates (p))
    ...   (:task t) (:method m :parameters () :task (t) :ordered-subtasks (and (a) (b)))
    ...   (:action a :parameters () :precondition () :effect (p))
    ...   (:action b :parameters () :precondition (p) :effect ()))''')
    >>> s = hddl.parse_problem('(define (problem s) (:domain d) (:init))')
    >>> r = explain(d, s, ["(a)", "(b)"])
    >>> r.status.value, r.roots
    ('explained', ('(t)',))
    >>> hddl.verify(d, r.problem, r.plan).ok
    True
    >>> r = explain(d, s, ["(a)", "(a)"])
    >>> r.status.value, r.prefix, r.unexplained, [str(b) for b in r.blocked]
    ('not-explained', 1, ('a', ()), ['m of (t) expected (b)'])
    """
    with paused_gc():
        try:
            return _explain(
                domain, problem_or_initial_state, actions, roots, use_network, interleave, goal,
                max_nodes, timeout,
            )
        except MemoryError:
            return _error("out of memory while explaining the actions", time.monotonic())


def _explain(
    domain: ast.Domain | str | os.PathLike[str],
    problem_or_initial_state: ast.Problem | str | os.PathLike[str] | Mapping[str, object],
    actions: ActionsInput,
    roots: str,
    use_network: bool,
    interleave: bool,
    goal: bool | None,
    max_nodes: int,
    timeout: float | None,
) -> ExplainResult:
    t0 = time.monotonic()
    deadline = math.inf if timeout is None else t0 + max(0.0, float(timeout))
    try:
        d = _load(domain, "domain")
        assert isinstance(d, ast.Domain)
        if isinstance(problem_or_initial_state, Mapping):
            p: ast.Domain | ast.Problem = _state_problem(problem_or_initial_state, d)
        else:
            p = _load(problem_or_initial_state, "problem")
    except (ParseError, OSError, ValueError) as exc:
        return _error(str(exc), t0)
    assert isinstance(d, ast.Domain) and isinstance(p, ast.Problem)
    steps, errors = _read_actions(actions)
    if errors:
        return ExplainResult(
            ExplainStatus.ERROR, message=errors[0].message, diagnostics=errors, time=time.monotonic() - t0
        )
    bad = _check_steps(d, p, steps)
    if bad is not None:
        return ExplainResult(
            ExplainStatus.ERROR, message=bad.message, diagnostics=[bad], time=time.monotonic() - t0
        )
    network_mode = use_network and p.htn is not None
    check_goal = network_mode if goal is None else goal
    if network_mode:
        d2, p2 = d, p
    else:
        try:
            d2, p2 = _root_problem(d, p, roots, interleave)
        except ValueError as exc:
            return _error(str(exc), t0)
    if not check_goal:
        p2 = _without_goal(p2)
    try:
        grounded = ground_with_all_actions(d2, p2, deadline=None if timeout is None else deadline)
    except GroundTimeout:
        return _result(ExplainStatus.TIMEOUT, "timeout while grounding", t0, len(steps), code="H933")
    except GroundError as exc:
        return _error(str(exc), t0)
    model = grounded.model
    search = _Search(model, steps, max_nodes, deadline)
    outcome = search.run()
    nodes = search.expanded
    n = len(steps)
    if outcome == "explained":
        assert search.solution is not None
        from . import build_plan

        built = build_plan(model, search.solution, model.total_order)
        plan, _ = finish_plan(built, flatten=(ROOT, WRAPPER))
        plan = _respell(plan, steps)
        target = p if network_mode else _problem_for(p, plan, interleave)
        if not check_goal:
            target = _without_goal(target)
        root_words = tuple(_words(plan, r) for r in plan.roots)
        msg = f"the {n} observed action{'s are' if n != 1 else ' is'} a refinement of " + (
            "the initial task network" if network_mode else f"{len(plan.roots)} root-task instance(s)"
        )
        return ExplainResult(
            ExplainStatus.EXPLAINED,
            msg,
            plan,
            target,
            prefix=n,
            length=n,
            roots=root_words,
            nodes=nodes,
            time=time.monotonic() - t0,
            diagnostics=[codes.make("H932", msg + ": " + (", ".join(root_words) or "(nothing)"))],
        )
    # the decision is made; now the longest prefix and what was expected after it
    if outcome == "not-explained" and search.run(exact=False) == "timeout":
        search.prefix_exact = False
    blocked = search.blocked()
    best = search.best
    first = steps[best] if best < n else None
    what = "the initial task network" if network_mode else "any sequence of root-task instances"
    if outcome == "timeout":
        status = ExplainStatus.TIMEOUT
        head = (
            f"undecided: {search.stop_reason}; so far the first {best} of {n} observed actions "
            f"are explained as the start of a refinement of {what}"
        )
        code = "H933"
    else:
        status = ExplainStatus.NOT_EXPLAINED
        code = "H931"
        if first is not None:
            head = (
                f"the observed actions are not a refinement of {what}: the first {best} of {n} "
                f"are explained, action {best} {_step_words(first)} is not"
            )
            if best >= search.executable:
                head += " (it is not executable in the state the actions before it reach)"
        elif search.goal_failed:
            head = f"the {n} observed actions refine {what} but do not reach the problem's :goal"
        else:
            head = (
                f"all {n} observed actions are explained as the start of a refinement of {what}, "
                "but no refinement ends there"
            )
    if status is ExplainStatus.NOT_EXPLAINED and not search.prefix_exact:
        head += " (the search for a longer explained prefix stopped at its budget)"
    detail = "; ".join(str(b) for b in blocked[:8])
    if len(blocked) > 8:
        detail += f"; and {len(blocked) - 8} more"
    message = head + (f"; {detail}" if detail else "")
    span = first.span if first is not None else None
    hint = None
    if blocked and first is not None:
        hint = (
            f"no method can produce {_step_words(first)} at this point; add it to the method that "
            f"should perform it, or a method that expects it"
        )
    return ExplainResult(
        status,
        message,
        prefix=best,
        length=n,
        unexplained=(first.name, first.args) if first is not None else None,
        blocked=blocked,
        nodes=nodes,
        time=time.monotonic() - t0,
        diagnostics=[codes.make(code, message, span, hint=hint)],
    )


def _error(message: str, t0: float) -> ExplainResult:
    return ExplainResult(
        ExplainStatus.ERROR,
        message,
        diagnostics=[codes.make("H934", message)],
        time=time.monotonic() - t0,
    )


def _result(status: ExplainStatus, message: str, t0: float, n: int, code: str) -> ExplainResult:
    return ExplainResult(
        status, message, length=n, diagnostics=[codes.make(code, message)], time=time.monotonic() - t0
    )


def _without_goal(p: ast.Problem) -> ast.Problem:
    from dataclasses import replace

    return replace(p, goal=None) if p.goal is not None else p


def _step_words(s: PlanStep) -> str:
    return "(" + " ".join((s.name, *s.args)) + ")"


def _words(plan: Plan, i: int) -> str:
    for d in plan.decompositions:
        if d.id == i:
            return "(" + " ".join((d.task, *d.args)) + ")"
    for s in plan.steps:
        if s.id == i:
            return _step_words(s)
    return str(i)


def _respell(plan: Plan, steps: list[PlanStep]) -> Plan:
    """The plan's steps carry the observed lines' spans (for located findings)."""
    out = tuple(
        PlanStep(s.id, s.name, s.args, o.span) for s, o in zip(plan.steps, steps, strict=True)
    )
    return Plan(out, plan.roots, plan.decompositions)


def _problem_for(p: ast.Problem, plan: Plan, interleave: bool) -> ast.Problem:
    """The given initial state with the explanation's root-task instances as its network."""
    from dataclasses import replace

    lines = {d.id: d for d in plan.decompositions}
    subs = []
    for j, r in enumerate(plan.roots):
        d = lines[r]
        subs.append(ast.Subtask(d.task, tuple(ast.Const(a) for a in d.args), id=f"r{j}"))
    network = ast.TaskNetwork(tuple(subs), ordered=not interleave)
    return replace(p, htn=ast.InitialNetwork((), network))


def _check_steps(d: ast.Domain, p: ast.Problem, steps: list[PlanStep]) -> Diagnostic | None:
    """H934 for a step naming no action, with the wrong arity, or an undeclared object."""
    acts = {key(a.name): a for a in reversed(d.actions)}
    objects = {key(o.name) for o in (*d.constants, *p.objects)}
    for i, s in enumerate(steps):
        a = acts.get(key(s.name))
        if a is None:
            return codes.make("H934", f"observed action {i} {_step_words(s)} names no action of the domain", s.span)
        if len(s.args) != len(a.parameters):
            return codes.make(
                "H934",
                f"observed action {i} {_step_words(s)} passes {len(s.args)} argument(s); "
                f"{a.name} takes {len(a.parameters)}",
                s.span,
            )
        for x in s.args:
            if key(x) not in objects:
                return codes.make(
                    "H934", f"observed action {i} {_step_words(s)} uses the undeclared object {x!r}", s.span
                )
    return None


def _first_sets(model: GroundModel, h: list[float]) -> list[int]:
    """Per task id, the visible actions (as a bitset over action ids) a refinement can start
    with; tasks with ``h == 0`` may produce no visible action, so the next ones show through."""
    first = [0 if a.hidden else 1 << i for i, a in enumerate(model.actions)]
    first.extend(0 for _ in model.tasks)
    changed = True
    while changed:
        changed = False
        for m in model.methods:
            if any(h[s] == INF for s in m.subtasks):
                continue
            f = 0
            if m.preds is None:
                for s in m.subtasks:
                    f |= first[s]
                    if h[s] > 0:
                        break
            else:
                # subtasks whose predecessors may all stay invisible can come first
                for j, s in enumerate(m.subtasks):
                    if all(h[m.subtasks[q]] == 0 for q in m.preds[j]):
                        f |= first[s]
            t = m.task
            if f | first[t] != first[t]:
                first[t] |= f
                changed = True
    return first


class _Search:
    """Best-first search over (observed actions consumed, network); see the module docstring."""

    def __init__(self, model: GroundModel, steps: list[PlanStep], max_nodes: int, deadline: float) -> None:
        self.model = model
        self.na = len(model.actions)
        self.total = model.total_order
        self.h = min_actions(model)
        self.first = _first_sets(model, self.h)
        self.order = _method_order(model, self.h)
        self.po = None if self.total else _PO(model, self.h)
        self.max_nodes = max(1, int(max_nodes))
        self.deadline = deadline
        self.n = len(steps)
        index: dict[tuple[str, tuple[str, ...]], int] = {}
        for i, a in enumerate(model.actions):
            if not a.hidden:
                index.setdefault((key(a.name), tuple(key(x) for x in a.args)), i)
        self.obs: list[int] = [index.get((key(s.name), tuple(key(x) for x in s.args)), -1) for s in steps]
        # the states the observation reaches; it stops at the first non-executable action
        self.states = [model.init]
        for o in self.obs:
            if o < 0 or not model.actions[o].applicable(self.states[-1]):
                break
            self.states.append(model.actions[o].apply(self.states[-1]))
        #: observed actions 0 .. executable-1 can be executed in order
        self.executable = len(self.states) - 1
        self.expanded = 0
        self.exact = True
        #: False when the search for the longest prefix stopped at its budget
        self.prefix_exact = True
        self.best = 0
        self.best_nodes: list[int] = []
        self.goal_failed = False
        self.stop_reason = ""
        self.solution: list[Op] | None = None
        self.pos: list[int] = []
        self.nets: list[object] = []
        self.parents: list[int] = []
        self.ops: list[list[Op]] = []

    def _tasks(self, net: object) -> list[int]:
        return list(net) if self.total else list(net.tasks.values())  # type: ignore[call-overload, attr-defined]

    def _viable(self, i: int, net: object) -> bool:
        """The sound prunings: enough actions left (not when looking for the longest prefix),
        and the next one can come first."""
        h = self.h
        tasks = self._tasks(net)
        if self.exact and sum(h[t] for t in tasks) > self.n - i:
            return False
        if i >= self.executable:
            # nothing more can be consumed: only a network that ends here can explain it all
            return self.exact and i == self.n
        nxt = self.obs[i]
        f = 0
        if self.total:
            for t in tasks:
                f |= self.first[t]
                if h[t] > 0:
                    break
        else:
            assert isinstance(net, _PONet)
            for o, t in net.tasks.items():
                if all(h[net.tasks[q]] == 0 for q in net.preds[o]):
                    f |= self.first[t]
        return bool(f >> nxt & 1)

    def _add(self, i: int, net: object, parent: int, ops: list[Op]) -> int:
        j = len(self.pos)
        self.pos.append(i)
        self.nets.append(net)
        self.parents.append(parent)
        self.ops.append(ops)
        if i > self.best:
            self.best = i
            self.best_nodes = []
        if i == self.best and len(self.best_nodes) < BEST_NODES:
            self.best_nodes.append(j)
        return j

    def _path(self, j: int) -> list[Op]:
        out: list[list[Op]] = []
        while j >= 0:
            out.append(self.ops[j])
            j = self.parents[j]
        return [op for step in reversed(out) for op in step]

    def _successors(self, i: int, net: object) -> Iterable[tuple[int, object, list[Op]]]:
        na = self.na
        model = self.model
        state = self.states[i] if i < len(self.states) else None
        if self.total:
            assert isinstance(net, tuple)
            head = net[0]
            rest = net[1:]
            if head >= na:
                for mi in self.order[head - na]:
                    yield i, model.methods[mi].subtasks + rest, [("m", mi)]
                return
            a = model.actions[head]
            if a.hidden:
                if state is not None and a.applicable(state):
                    yield i, rest, [("a", head)]
            elif i < self.executable and self.obs[i] == head:
                yield i + 1, rest, [("a", head)]
            return
        assert isinstance(net, _PONet) and self.po is not None
        frontier = sorted(o for o, p in net.preds.items() if not p)
        if any(net.tasks[o] >= na for o in frontier):
            yield from ((i, n2, ops) for _, n2, ops in self.po.successors(0, net))
            return
        for occ in frontier:
            t = net.tasks[occ]
            a = model.actions[t]
            if a.hidden:
                ok, i2 = state is not None and a.applicable(state), i
            else:
                ok, i2 = i < self.executable and self.obs[i] == t, i + 1
            if not ok:
                continue
            tasks = dict(net.tasks)
            del tasks[occ]
            preds = {o: (p - {occ} if occ in p else p) for o, p in net.preds.items() if o != occ}
            yield i2, _PONet(tasks, preds), [("a", occ, t)]

    def _key(self, net: object) -> object:
        return net if self.total else net.canonical()  # type: ignore[attr-defined]

    def run(self, exact: bool = True) -> str:
        """``exact``: decide whether the whole sequence is explained.  Otherwise find the
        longest prefix some refinement starts with (no pruning by the actions left, which
        would hide prefixes) and what the hierarchy expected after it."""
        self.exact = exact
        self.best = 0
        self.best_nodes = []
        self.pos, self.nets, self.parents, self.ops = [], [], [], []
        model = self.model
        if self.h[model.top] == INF:
            self._add(0, (model.top,) if self.total else _PONet({0: model.top}, {0: frozenset()}), -1, [])
            return "not-explained"
        start: object = (model.top,) if self.total else _PONet({0: model.top}, {0: frozenset()})
        root = self._add(0, start, -1, [])
        visited: set[tuple[int, object]] = {(0, self._key(start))}
        counter = itertools.count()
        # (tier, -consumed, size, tie, node): tier 1 holds nodes that cannot lead to an
        # explanation but reached the longest prefix; they are decomposed further only to say
        # what the hierarchy expected there, after every tier-0 node, and a bounded number
        heap: list[tuple[int, int, int, int, int]] = [(0, 0, 1, 0, root)]
        diagnostic = 0
        spent = self.expanded
        while heap:
            tier, _, _, _, j = heapq.heappop(heap)
            if tier:
                if self.pos[j] < self.best or diagnostic >= DIAGNOSTIC_NODES:
                    continue
                diagnostic += 1
            self.expanded += 1
            if not exact and self.expanded - spent > PREFIX_NODES:
                self.prefix_exact = False
                return "not-explained"
            if self.expanded > self.max_nodes:
                self.stop_reason = f"the node budget of {self.max_nodes} expansions was used up"
                return "timeout"
            if self.expanded & 0x3F == 0 and time.monotonic() > self.deadline:
                self.stop_reason = "the time limit passed"
                return "timeout"
            i, net = self.pos[j], self.nets[j]
            for i2, n2, ops in self._successors(i, net):
                size = len(n2) if self.total else len(n2.tasks)  # type: ignore[arg-type, attr-defined]
                if not size:
                    if not exact:
                        self._add(i2, n2, j, ops)  # a prefix, and nothing expected after it
                        continue
                    if i2 == self.n:
                        if model.goal_possible and model.goal_holds(self.states[i2]):
                            self.solution = self._path(j) + ops
                            return "explained"
                        self.goal_failed = True
                    continue
                k = (i2, self._key(n2))
                if k in visited:
                    continue
                visited.add(k)
                # kept even when pruned: it explains a prefix, and says what it expected next
                c = self._add(i2, n2, j, ops)
                if not tier and self._viable(i2, n2):
                    heapq.heappush(heap, (0, -i2, size, -next(counter), c))
                elif not exact and i2 == self.best and i2 < self.n:
                    heapq.heappush(heap, (1, -i2, size, -next(counter), c))
        return "not-explained"

    # -- diagnosis ---------------------------------------------------------------------

    def blocked(self) -> tuple[Blocked, ...]:
        """For the nodes that reached the longest prefix: the method each next task belongs to
        and what it is.  Where the hierarchy got down to actions (or method preconditions),
        those say most; otherwise the compound tasks it could not start."""
        model = self.model
        na = self.na
        leaves: dict[Blocked, None] = {}
        starts: dict[Blocked, None] = {}
        for j in self.best_nodes:
            parent_of, task_of, front = self._replay(self._path(j), self.nets[j])
            for occ in front:
                owner = parent_of.get(occ)
                if owner is None:
                    continue
                pocc, mi = owner
                t = task_of[occ]
                if t >= na:
                    if model.tasks[t - na].name in _HELPERS:
                        continue
                    expected = self._starts(t)
                    if not expected:
                        continue
                elif model.actions[t].hidden:
                    expected = f"precondition of {model.methods[mi].name}"
                else:
                    expected = model.task_name(t)
                if model.tasks[task_of[pocc] - na].name in _HELPERS:
                    b = Blocked("the initial task network", "(no method)", expected)
                else:
                    b = Blocked(model.task_name(task_of[pocc]), model.methods[mi].name, expected)
                (starts if t >= na else leaves)[b] = None
        return tuple(leaves or starts)

    def _starts(self, t: int, most: int = 3) -> str:
        """``(task ...)``, starting with one of its first actions (a few named)."""
        f = self.first[t]
        names: list[str] = []
        i = 0
        while f and len(names) <= most:
            if f & 1:
                names.append(self.model.task_name(i))
            f >>= 1
            i += 1
        if not names:
            return ""
        shown = " or ".join(names[:most]) + (" or ..." if len(names) > most else "")
        return f"{self.model.task_name(t)}, which starts with {shown}"

    def _replay(
        self, ops: list[Op], net: object
    ) -> tuple[dict[int, tuple[int, int]], dict[int, int], list[int]]:
        """Occurrence -> (parent occurrence, method), occurrence -> task, and the occurrences
        of ``net`` (the node's network) that can come next: the head in a total order, the
        unconstrained ones otherwise."""
        model = self.model
        parent_of: dict[int, tuple[int, int]] = {}
        task_of: dict[int, int] = {0: model.top}
        if self.total:
            front = [0]
            counter = 1
            for op in ops:
                occ = front.pop(0)
                if op[0] == "m":
                    mi = op[1]
                    m = model.methods[mi]
                    new = list(range(counter, counter + len(m.subtasks)))
                    counter += len(new)
                    for k, s in zip(new, m.subtasks, strict=True):
                        task_of[k] = s
                        parent_of[k] = (occ, mi)
                    front[0:0] = new
            return parent_of, task_of, front[:1]
        for op in ops:
            if op[0] == "m":
                assert len(op) == 4
                _, occ, mi, kids = op
                m = model.methods[mi]
                for k, s in zip(kids, m.subtasks, strict=True):
                    task_of[k] = s
                    parent_of[k] = (occ, mi)
        assert isinstance(net, _PONet)
        return parent_of, task_of, sorted(o for o, p in net.preds.items() if not p)
