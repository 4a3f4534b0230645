"""Extraction: HTN-Maker's goal regression over one trace, giving candidate method segments.

For every point ``j`` of a trace at which an annotated task's effect becomes true, the effect is
regressed backwards over the trace (see ``docs/htn-maker.md``): a step is *relevant* when it
supplies a needed literal — an action through its effects, an already recognised task instance
through its annotated effect — and a relevant step's precondition replaces the literals it
supplies.  Preconditions that are not conjunctions of literals (a task's ``(or (exists ...)
...)``) are regressed through the literals that witnessed them in the trace
(:meth:`.traces.Schemas.witness`).  At every start where the regressed literals and the task's
precondition hold, a :class:`Candidate` is recorded: its steps, its ground precondition, and
the segment of the trace it came from.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import hddl
from hddl.ast import Atom, Domain, Task, Var, key

from .traces import (
    GroundAtom,
    LearnerError,
    Literal,
    Schemas,
    Trace,
    conjunct_literals,
    holds_literals,
)

__all__ = ["Candidate", "HTNMakerOptions", "Instance", "Session", "Step"]


@dataclass(frozen=True)
class Step:
    """A relevant step of a method being learned: an action or a task instance."""

    name: str
    args: tuple[str, ...]
    is_task: bool
    start: int
    end: int
    #: what the step needs and what it changes in the demonstration (ground literals): the
    #: interface by which two steps' independence is judged (see :mod:`.generalise`)
    needs: frozenset[Literal] = field(default=frozenset(), compare=False)
    changes: frozenset[Literal] = field(default=frozenset(), compare=False)


@dataclass(frozen=True)
class Instance:
    """A task instance recognised in a trace: achieved at ``end`` by the segment from ``start``."""

    task: Task
    args: tuple[str, ...]
    start: int
    end: int
    #: what the demonstrated segment needed at its start (its candidate's regressed
    #: precondition): more than the task's annotated precondition promises -- the cook at the
    #: pile before fetching from it -- and what judges its independence of other steps
    needs: frozenset[Literal] = field(default=frozenset(), compare=False)


@dataclass
class Candidate:
    """One demonstrated segment explained by a method-to-be (ground, before lifting)."""

    task: Task
    task_args: tuple[str, ...]
    steps: tuple[Step, ...]
    pre: frozenset[Literal]
    trace: str
    start: int
    end: int


@dataclass
class HTNMakerOptions:
    """Bounds that keep the learned domain small, and the generalisation switches."""

    #: the most subtasks a learned method may have
    max_subtasks: int = 10
    #: the most steps a regression may look back over
    max_lookback: int = 40
    #: the most search nodes of one regression (it branches over actions and task instances)
    max_nodes: int = 4000
    #: let a task instance supply what its demonstrated segment made true besides its
    #: annotated effect (see ``Session._regress``)
    side_effects: bool = True
    #: an action that a recognised task instance spans alone is only explained through that
    #: task (``go-to`` instead of ``move``): one method per task, not one per primitive spelling
    prefer_tasks: bool = True
    #: merge methods (subsumption up to roles, optional subtasks and independent reorderings;
    #: see :mod:`.generalise`)
    generalise: bool = True
    #: replay every demonstration that names its goal and keep only the methods the replays
    #: use (see :mod:`.pruning`); ``False`` keeps every merged method
    prune: bool = True
    #: the planner's search expansions per replay of a demonstration (a node budget, not a
    #: time limit: the learned domain must not depend on the machine's speed or load)
    replay_nodes: int = 320_000
    #: the planner's search for the replays (see :func:`hddl.plan`)
    replay_search: str = "auto"


@functools.cache
def task_effect_literals(task: Task, args: tuple[str, ...]) -> frozenset[Literal] | None:
    """The ground effect of an annotated task instance (None: not a conjunction of literals).
    Cached: the regression asks for the same instances at every search node."""
    b = {key(p.name): a for p, a in zip(task.parameters, args, strict=True)}
    return conjunct_literals(task.effect, b, strict=True)


def _binding(task: Task, args: tuple[str, ...]) -> dict[str, str]:
    return {key(p.name): a for p, a in zip(task.parameters, args, strict=True)}


StepInfo = tuple[set[Literal], set[GroundAtom], set[GroundAtom], set[Literal]]


class Session:
    """Extraction over a sequence of traces; ``candidates`` collects what every trace gave."""

    def __init__(self, domain: Domain, tasks: Sequence[Task], options: HTNMakerOptions) -> None:
        self.domain = domain
        self.tasks = [t for t in tasks if t.effect is not None]
        self.options = options
        self.candidates: list[Candidate] = []

    def run_trace(self, trace: Trace) -> None:
        sch = Schemas(self.domain, trace.objects)
        state = frozenset(
            (key(a.predicate), tuple(key(x.name) for x in a.args)) for a in trace.init
        )
        states = [state]
        step_info: list[StepInfo] = []
        for i, (name, args) in enumerate(trace.actions):
            a = sch.action(name)
            b = sch.bind(a, args)
            if not sch.holds(a.precondition, b, state):
                raise LearnerError(
                    f"{trace.name}: step {i + 1} ({name} {' '.join(args)}) is not applicable in the "
                    "state the trace reaches"
                )
            adds, dels = sch.effects(a.effect, b, state)
            pre = sch.literals(a.precondition, b)
            if pre is None:  # not a conjunction: regress through what witnessed it here
                pre = set(sch.witness(a.precondition, b, state) or ())
            state = frozenset((state - dels) | adds)
            states.append(state)
            supplied = {(True, p, x) for p, x in adds} | {(False, p, x) for p, x in dels - adds}
            step_info.append((pre, adds, dels, supplied))

        instances: list[Instance] = []
        for j in range(1, len(states)):
            for task in self.tasks:
                for args in self._groundings(task, sch, states[j], states[j - 1]):
                    for cand in self._regress(task, args, j, trace, sch, states, step_info, instances):
                        self.candidates.append(cand)
                        inst = Instance(task, args, cand.start, j, cand.pre)
                        if inst not in instances:
                            instances.append(inst)

    @staticmethod
    def _achieves_own(goal: frozenset[Literal], args: tuple[str, ...], start: frozenset[GroundAtom]) -> bool:
        """A method must make true some goal literal about the task's own arguments.

        Without this rule a task such as ``make-clear ?b`` with effect ``(and (clear ?b)
        (hand-empty))`` would "become true" for every block that was clear already whenever the
        hand is emptied, and each such point would give a method that does nothing for ``?b``.
        """
        own = [lit for lit in goal if set(lit[2]) & set(args)]
        if not own:
            return True
        return any(((p, a) in start) != pos for pos, p, a in own)

    def _groundings(
        self, task: Task, sch: Schemas, now: frozenset[GroundAtom], before: frozenset[GroundAtom]
    ) -> list[tuple[str, ...]]:
        """Argument tuples for which the task's effect holds now and did not hold before."""
        found: set[tuple[str, ...]] = set()
        pos = [c for c in hddl.ast.conjuncts(task.effect) if isinstance(c, Atom)]
        if not pos:
            return []
        params = [key(p.name) for p in task.parameters]
        # match the first positive effect atom against the state to bind variables, then check all
        for seed in pos:
            for pred, args in now:
                if pred != key(seed.predicate) or len(args) != len(seed.args):
                    continue
                b: dict[str, str] = {}
                ok = True
                for t, v in zip(seed.args, args, strict=True):
                    if isinstance(t, Var):
                        k = key(t.name)
                        if b.setdefault(k, v) != v:
                            ok = False
                    elif key(t.name) != v:
                        ok = False
                if not ok:
                    continue
                free = [p for p in params if p not in b]
                domains = [
                    sch.of_type(hddl.ast.type_names(p.type))
                    for p in task.parameters
                    if key(p.name) in free
                ]
                for combo in itertools.product(*domains):
                    full = dict(b)
                    full.update(zip(free, combo, strict=True))
                    targs = tuple(full[p] for p in params)
                    if targs in found:
                        continue
                    lits = task_effect_literals(task, targs)
                    if lits is None or not holds_literals(lits, now) or holds_literals(lits, before):
                        continue
                    # each task argument must be a typed object of the trace
                    if not all(
                        any(sch.is_a(sch.objects.get(o, ""), t) for t in hddl.ast.type_names(p.type))
                        for o, p in zip(targs, task.parameters, strict=True)
                    ):
                        continue
                    found.add(targs)
        return sorted(found)

    def _regress(
        self,
        task: Task,
        args: tuple[str, ...],
        j: int,
        trace: Trace,
        sch: Schemas,
        states: list[frozenset[GroundAtom]],
        step_info: list[StepInfo],
        instances: list[Instance],
    ) -> list[Candidate]:
        goal = task_effect_literals(task, args)
        binding = _binding(task, args)
        if goal is None:
            return []
        out: list[Candidate] = []
        seen: set[tuple[tuple[Step, ...], frozenset[Literal]]] = set()
        lowest = max(0, j - self.options.max_lookback)
        nodes = [0]

        def options_at(p: int, needed: set[Literal], steps: list[Step]) -> tuple[list[tuple[Step, set[Literal]]], bool]:
            """The relevant steps ending at ``p`` (the action, then task instances), and
            whether the action there is irrelevant (so it may be skipped)."""
            opts: list[tuple[Step, set[Literal]]] = []
            pre, adds, dels, supplied = step_info[p - 1]
            relevant = bool(needed & supplied)
            action_opt: tuple[Step, set[Literal]] | None = None
            if relevant:
                clobbers = [
                    lit for lit in needed - supplied
                    if (lit[0] and (lit[1], lit[2]) in dels) or (not lit[0] and (lit[1], lit[2]) in adds)
                ]
                if not clobbers:
                    name, targs = trace.actions[p - 1]
                    st = Step(sch.action(name).name, tuple(key(x) for x in targs), False, p - 1, p,
                              frozenset(pre), frozenset(supplied))
                    action_opt = (st, (needed - supplied) | pre)
            tightest: dict[tuple[str, tuple[str, ...]], Instance] = {}
            for inst in instances:
                if inst.end != p or inst.start >= p:
                    continue
                k = (key(inst.task.name), inst.args)
                # the tightest demonstrated segment of each task instance: it carries the fewest
                # side effects, so methods lean least on what the annotation does not promise
                if k not in tightest or inst.start > tightest[k].start:
                    tightest[k] = inst
            wraps_action = False
            for k in sorted(tightest):
                inst = tightest[k]
                if k == (key(task.name), args):
                    # the task's own instance as a step: alone it is useless, and before other
                    # steps it means the effect held already and was lost and won again by them
                    # (clear b, then move another block) -- and it recurses without progress
                    continue
                eff = task_effect_literals(inst.task, inst.args) or frozenset()
                # a task instance is relevant for what it achieves about its own arguments; one
                # that would only supply an argument-free literal (the free gripper) as a side
                # effect gives methods that call tasks for nothing
                own = {lit for lit in eff if set(lit[2]) & set(inst.args)} if inst.args else eff
                if needed & own:
                    # the task's precondition as it was witnessed where the instance started
                    ipre = sch.witness(inst.task.precondition, _binding(inst.task, inst.args), states[inst.start])
                    if ipre is None:
                        continue  # cannot happen for a recognised instance; be safe
                    supplied_by = set(eff)
                    if self.options.side_effects:
                        # what the demonstrated segment made true on the way (a cook filling a
                        # pot ends up at the pot): not promised by the task's annotation, so a
                        # method relying on it may fail for other refinements -- the planner
                        # then tries another method -- but without it no method could chain
                        # such tasks
                        before, after = states[inst.start], states[inst.end]
                        supplied_by |= {(True, q, a) for q, a in after - before}
                        supplied_by |= {(False, q, a) for q, a in before - after}
                    if action_opt is not None and needed & supplied <= supplied_by:
                        wraps_action = True
                    # its needs for independence are what its segment needed, not only the
                    # annotation: a fetch from a pile needs the cook there, so a walk away
                    # from the pile does not commute with it (see generalise._independent)
                    st = Step(inst.task.name, inst.args, True, inst.start, inst.end,
                              ipre | inst.needs, frozenset(supplied_by))
                    opts.append((st, (needed - supplied_by) | ipre))
            if action_opt is not None and not (self.options.prefer_tasks and wraps_action):
                opts.insert(0, action_opt)
            return opts, not relevant

        def visit(p: int, needed: set[Literal], steps: list[Step]) -> None:
            nodes[0] += 1
            if nodes[0] > self.options.max_nodes:
                return
            if steps and holds_literals(needed, states[p]) and self._achieves_own(goal, args, states[p]):
                own_pre = sch.witness(task.precondition, binding, states[p])
                if own_pre is not None:
                    sig = (tuple(steps), frozenset(needed | own_pre))
                    if sig not in seen:
                        seen.add(sig)
                        out.append(Candidate(task, args, tuple(steps), frozenset(needed | own_pre), trace.name, p, j))
            if len(steps) >= self.options.max_subtasks or p <= lowest:
                return
            opts, skippable = options_at(p, needed, steps)
            # task instances first, the tightest spans first: compact (and recursive) methods
            # are found before the node budget goes to long primitive ones
            for st, new_needed in sorted(opts, key=lambda o: (not o[0].is_task, o[0].start)):
                visit(st.start, new_needed, [st, *steps])
            if skippable and steps:  # the last step must be relevant; earlier ones may be skipped
                visit(p - 1, needed, steps)

        visit(j, set(goal), [])
        return out
