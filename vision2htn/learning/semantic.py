"""Stage 5 of a check: does a valid domain do what the demonstrations showed?

Run on a domain that passed the syntactic stages, for

- every demonstration with a **trace** (``trace.json`` beside the video, or a trace perceived
  from the frames): does the hierarchy explain the demonstrated action sequence
  (``hddl.explain``)?  If not: the longest explained prefix, the first unexplained action and the
  tasks whose methods could not continue (H970);
- every **demonstration problem** (``learn(..., check_problems=[...])``): does the domain solve
  the PDDL problem (goal problem → ``hddl.plan`` → ``hddl.verify``)?
  If not, task insertion (``hddl.plan(..., insertion=True, max_insertions=K)``) names the missing
  actions: "solved only with 2 inserted actions — ``(drop-off-to-table bob t1 dish1)`` after
  step 6 …" (H973), or says that even K insertions do not suffice (H971); a planner that runs
  out of budget is H972 — *undecided*: not a pass (the domain is not ``consistent``), but not a
  finding to repair either.

All checks of one attempt share one budget (``budget``, default 10 s): each check gets what is
left divided by the checks still to run, so a quick check leaves its time to the later ones and
the stage adds at most about ``budget`` seconds to an attempt.  With ``max_nodes`` set instead,
every check gets that many search expansions and no deadline: its verdict is then the same on
every machine and under any load (what reproducible runs and tests use), and a check that runs
out is undecided "no plan within N nodes".

Each finding is a :class:`hddl.Diagnostic` with a registered code (H970–H979) and a concrete
hint — among others the primitive actions that no method uses, the usual reason the study's
domains cannot hand items over.  :func:`check` returns a :class:`SemanticReport`: the findings,
one :class:`CheckOutcome` per check and the time spent.

>>> import hddl
>>> d = hddl.parse_domain('''(define (domain d) (:predicates (p) (q))
...   (:task t) (:method m :task (t) :ordered-subtasks (a))
...   (:action a :effect (p)) (:action b :effect (q)))''')
>>> unused_actions(d)
['b']
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import hddl
from hddl import Diagnostic, Domain, Problem, Report, TaskAnnotations
from hddl.codes import make

__all__ = [
    "CheckOutcome",
    "DemoTrace",
    "SemanticContext",
    "SemanticReport",
    "check",
    "find_trace",
    "load_demo_trace",
    "unused_actions",
]


#: the least time a single check gets, even when the attempt's budget is spent
MIN_CHECK_SECONDS = 0.5


@dataclass(frozen=True, slots=True)
class DemoTrace:
    """A demonstration's action sequence and the state it starts from."""

    name: str
    #: the initial state as a problem without a task network (objects and :init)
    problem: Problem
    #: ``(action, args)`` in order
    actions: tuple[tuple[str, tuple[str, ...]], ...]
    source: str


@dataclass(frozen=True, slots=True)
class SemanticContext:
    """What the semantic stage checks a domain against, and its limits."""

    traces: tuple[DemoTrace, ...] = ()
    #: (name, PDDL problem) of each demonstration problem
    problems: tuple[tuple[str, Problem], ...] = ()
    tasks: TaskAnnotations | None = None
    #: seconds for all checks of one attempt, shared among them (each gets at least
    #: :data:`MIN_CHECK_SECONDS`)
    budget: float = 10.0
    #: search expansions per check, with no deadline (None: the time ``budget`` applies)
    max_nodes: int | None = None
    max_insertions: int = 4
    roots: str = "auto"

    @property
    def empty(self) -> bool:
        return not self.traces and not self.problems


@dataclass(slots=True)
class CheckOutcome:
    """One check: ``kind`` ``trace`` or ``problem``, its verdict and a one-line summary."""

    kind: str
    name: str
    #: passed, failed, skipped
    verdict: str
    line: str
    #: inserted actions a solution needed (problems; None: not computed)
    distance: int | None = None
    time_s: float = 0.0


@dataclass(slots=True)
class SemanticReport:
    report: Report = field(default_factory=lambda: Report([]))
    outcomes: list[CheckOutcome] = field(default_factory=list)
    time_s: float = 0.0

    @property
    def consistent(self) -> bool:
        """Every check passed (skipped ones count neither way; an undecided one is not a pass)."""
        return all(o.verdict in ("passed", "skipped") for o in self.outcomes)

    @property
    def failed(self) -> int:
        return sum(o.verdict == "failed" for o in self.outcomes)

    @property
    def undecided(self) -> int:
        """Checks that ran out of their share of the budget: not a pass, not a finding to
        repair (a time or node limit proves nothing about the domain)."""
        return sum(o.verdict == "undecided" for o in self.outcomes)


def unused_actions(domain: Domain) -> list[str]:
    """The primitive actions that no method (of any task) uses as a subtask, in domain order."""
    used = {hddl.ast.key(s.task) for m in domain.methods for s in m.network.subtasks}
    return [a.name for a in domain.actions if hddl.ast.key(a.name) not in used]


# ----------------------------------------------------------------------------------------------
# inputs


def find_trace(demo: str | os.PathLike[str]) -> Path | None:
    """The ``trace.json`` of a demonstration: beside a video, or inside a demo folder."""
    p = Path(demo)
    for candidate in (p / "trace.json", p.parent / "trace.json" if p.suffix else None):
        if candidate is not None and candidate.is_file():
            return candidate
    return None


def load_demo_trace(path: str | os.PathLike[str], domain: Domain) -> DemoTrace:
    """Read a ``trace.json`` (format ``vision2htn-trace/1``) as a :class:`DemoTrace` for
    ``domain``.  Raises :class:`ValueError` for a file that is no trace."""
    from ..render.trace import load_trace

    t = load_trace(Path(path))
    objects = " ".join(f"{o} - {ty}" for o, ty in t.objects.items())
    text = (f"(define (problem {_name(t.problem) or 'demo'}) (:domain {domain.name})\n"
            f"  (:objects {objects})\n  (:init {' '.join(t.initial_state)}))")
    parsed = hddl.load(text, kind="problem", filename=str(path))
    if not isinstance(parsed.node, Problem) or not parsed.report.ok:
        raise ValueError(f"{path}: the trace's initial state is not a valid problem:\n"
                         f"{parsed.report.to_text(summary=False)}")
    actions = tuple((s.action, tuple(s.args)) for s in t.steps)
    return DemoTrace(_name(Path(path).parent.name) or t.problem, parsed.node, actions, str(path))


def _name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "-" for c in text).strip("-")


# ----------------------------------------------------------------------------------------------
# the checks


def _step(name: str, args: Sequence[str]) -> str:
    return f"({' '.join([name, *args])})"


def _unused_hint(domain: Domain, names: Sequence[str] = ()) -> str:
    unused = unused_actions(domain)
    wanted = [n for n in names if hddl.ast.key(n) in {hddl.ast.key(u) for u in unused}] or unused
    if not wanted:
        return ""
    listed = ", ".join(f"`{n}`" for n in wanted)
    return f"no method of any task uses {listed}"


def _within(ctx: SemanticContext, limit: float | None) -> str:
    """What a check was bounded by, for its message: ``within 2000 nodes`` / ``within 3.5 s``."""
    return f"within {ctx.max_nodes} nodes" if limit is None else f"within {limit:.1f} s"


def _check_trace(domain: Domain, trace: DemoTrace, ctx: SemanticContext,
                 limit: float | None) -> tuple[CheckOutcome, list[Diagnostic]]:
    t0 = time.perf_counter()
    where = f"demo {trace.name}"
    if ctx.max_nodes is None:  # explain's own node bound, under the time share
        res = hddl.explain(domain, trace.problem, list(trace.actions), roots=ctx.roots, timeout=limit)
    else:
        res = hddl.explain(domain, trace.problem, list(trace.actions), roots=ctx.roots,
                           timeout=limit, max_nodes=ctx.max_nodes)
    n = len(trace.actions)
    took = time.perf_counter() - t0
    if res.status is hddl.ExplainStatus.EXPLAINED:
        return CheckOutcome("trace", trace.name, "passed", f"trace {trace.name}: explained ({n} steps)",
                            time_s=took), []
    if res.status is not hddl.ExplainStatus.NOT_EXPLAINED:
        timeout = res.status is hddl.ExplainStatus.TIMEOUT
        verdict = "undecided" if timeout else "not checked"
        line = f"trace {trace.name}: {verdict}"
        if timeout:
            line += f" (no explanation {_within(ctx, limit)})"
        return (CheckOutcome("trace", trace.name, "undecided" if timeout else "skipped",
                             line, time_s=took),
                [make("H975", f"demo `{trace.name}`: the trace was {verdict}: {res.message}", context=where)])
    msg = f"demo `{trace.name}`: the hierarchy explains only the first {res.prefix} of {n} demonstrated actions"
    first_name = ""
    if res.unexplained is not None:
        first_name = res.unexplained[0]
        msg += f"; step {res.prefix + 1}, `{_step(*res.unexplained)}`, is not explained"
    elif res.prefix == n:
        msg += "; every action fits a refinement, but no refinement ends after the last one"
    blocked = [str(b) for b in res.blocked[:4]]
    if blocked:
        msg += "; where it stopped: " + "; ".join(f"`{b}`" for b in blocked)
    unused = _unused_hint(domain, [first_name] if first_name else ())
    if first_name and f"`{first_name}`" in unused:
        hint = f"{unused}: add `{first_name}` to the method that should produce it"
    else:
        hint = ("add or change a method so that some task decomposes into the demonstrated "
                "sequence from this step on (or relax the precondition that blocks it)")
    diag = make("H970", msg, hint=hint, context=where)
    line = f"trace {trace.name}: {res.prefix} of {n} steps explained"
    return CheckOutcome("trace", trace.name, "failed", line, time_s=took), [diag]


def _check_problem(domain: Domain, name: str, problem: Problem, ctx: SemanticContext,
                   limit: float | None) -> tuple[CheckOutcome, list[Diagnostic]]:
    t0 = time.perf_counter()
    where = f"problem {name}"
    try:
        g = hddl.build_goal_problem(domain, problem, tasks=ctx.tasks, roots=ctx.roots)
    except hddl.GoalProblemError as exc:
        first = next(iter(exc.diagnostics), None)
        why = first.message if first is not None else str(exc)
        return (CheckOutcome("problem", name, "failed", f"{where}: no goal problem ({why})",
                             time_s=time.perf_counter() - t0),
                [make("H971", f"demo problem `{name}`: no goal problem can be built: {why}",
                      hint="the domain must keep the PDDL domain's predicates and have root tasks "
                      "that can reach the goal", context=where)])
    res = hddl.plan(g.domain, g.problem, timeout=limit, max_nodes=ctx.max_nodes)
    if res.status is hddl.PlanStatus.SOLVED and res.plan is not None:
        ver = hddl.verify(g.domain, g.problem, res.plan)
        if ver.ok:
            return (CheckOutcome("problem", name, "passed", f"{where}: solved ({len(res.plan.steps)} steps)",
                                 distance=0, time_s=time.perf_counter() - t0), [])
        return (CheckOutcome("problem", name, "skipped", f"{where}: plan rejected by the verifier",
                             time_s=time.perf_counter() - t0),
                [make("H975", f"demo problem `{name}`: the planner's plan was rejected by the "
                      f"verifier ({ver.errors[0].message if ver.errors else '?'}); not counted",
                      context=where)])
    if res.status in (hddl.PlanStatus.TIMEOUT, hddl.PlanStatus.NODE_LIMIT):
        within = _within(ctx, limit)
        return (CheckOutcome("problem", name, "undecided", f"{where}: no plan {within}",
                             time_s=time.perf_counter() - t0),
                [make("H972", f"demo problem `{name}`: no plan found {within}",
                      hint="the decomposition may be too deep or recursive without a base case; "
                      "make the methods' preconditions select the right method", context=where)])
    if res.status is not hddl.PlanStatus.UNSOLVABLE:
        return (CheckOutcome("problem", name, "skipped", f"{where}: planner {res.status.value}",
                             time_s=time.perf_counter() - t0),
                [make("H975", f"demo problem `{name}`: not checked: planner {res.status.value}: "
                      f"{res.message}", context=where)])
    remaining = None if limit is None else max(0.5, limit - (time.perf_counter() - t0))
    distance, inserted, note = _insertion(g.domain, g.problem, ctx.max_insertions, remaining,
                                          max_nodes=ctx.max_nodes)
    hint_unused = _unused_hint(domain, [s.split(" ")[0].strip("(") for _, s in inserted])
    if distance is not None and inserted:
        steps = "; ".join(f"`{s}` after step {pos}" if pos else f"`{s}` at the start"
                          for pos, s in inserted[:8])
        more = f" (and {len(inserted) - 8} more)" if len(inserted) > 8 else ""
        msg = (f"demo problem `{name}`: solved only with {distance} inserted action(s) — "
               f"{steps}{more}")
        if hint_unused:
            msg += f"; {hint_unused}"
        diag = make("H973", msg, hint="add the inserted actions to the methods that should produce "
                    "them (or a method that does), so that the hierarchy alone solves the problem",
                    context=where)
        return (CheckOutcome("problem", name, "failed", f"{where}: solved with {distance} inserted",
                             distance=distance, time_s=time.perf_counter() - t0), [diag])
    msg = f"demo problem `{name}`: unsolvable by the hierarchy"
    msg += f" ({note})" if note else ""
    if hint_unused:
        msg += f"; {hint_unused}"
    diag = make("H971", msg, hint="the methods cannot produce a plan that reaches the goal: check that "
                "every step the demonstration needs is a subtask of some method", context=where)
    return (CheckOutcome("problem", name, "failed", f"{where}: unsolvable",
                         time_s=time.perf_counter() - t0), [diag])


def _insertion(domain: Domain, problem: Problem, k: int, timeout: float | None, *,
               max_nodes: int | None = None) -> tuple[int | None, list[tuple[int, str]], str]:
    """(distance, [(after step, action text)], note) by task insertion, when the toolkit has it;
    bounded by ``timeout`` seconds or, with ``timeout=None``, by ``max_nodes`` expansions."""
    if k <= 0:
        return None, [], ""
    res = hddl.plan(domain, problem, timeout=timeout, insertion=True, max_insertions=k,
                    max_nodes=max_nodes)
    if res.status is not hddl.PlanStatus.SOLVED or res.plan is None:
        if res.status is hddl.PlanStatus.UNSOLVABLE:
            return None, [], f"not even with {k} inserted action(s)"
        within = f"{max_nodes} nodes" if timeout is None else f"{timeout:.1f} s"
        return None, [], f"task insertion: {res.status.value} within {within}"
    inserted = inserted_steps(res)
    return len(inserted), inserted, ""


def inserted_steps(result: hddl.PlanResult) -> list[tuple[int, str]]:
    """The inserted actions of a task-insertion :class:`hddl.PlanResult`: (number of the
    hierarchy's steps that run before it, ``(action args)``), in plan order."""
    return [(ins.after, ins.action) for ins in result.insertions]


def check(domain: Domain, ctx: SemanticContext) -> SemanticReport:
    """Every semantic check of ``ctx`` on a (syntactically valid) ``domain``."""
    t0 = time.perf_counter()
    out = SemanticReport()
    diags: list[Diagnostic] = []
    # one budget for the whole attempt, shared fairly: each check may use what is left divided
    # by the checks still to run (time a quick check leaves goes to the later ones)
    deadline = t0 + ctx.budget
    todo = len(ctx.traces) + len(ctx.problems)

    def share() -> float | None:
        nonlocal todo
        if ctx.max_nodes is not None:
            return None  # a node budget per check, no deadline: the same verdict under any load
        limit = max(MIN_CHECK_SECONDS, (deadline - time.perf_counter()) / max(1, todo))
        todo -= 1
        return limit

    for trace in ctx.traces:
        outcome, found = _check_trace(domain, trace, ctx, share())
        out.outcomes.append(outcome)
        diags.extend(found)
    for name, problem in ctx.problems:
        outcome, found = _check_problem(domain, name, problem, ctx, share())
        out.outcomes.append(outcome)
        diags.extend(found)
    out.report = Report(diags)
    out.time_s = time.perf_counter() - t0
    return out
