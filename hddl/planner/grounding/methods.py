"""Pass 3, methods: lifted methods compiled for joins, their networks' orders, and their
instantiation bottom-up (from the action instances, to a fixpoint over compound tasks) or,
when that explodes, top-down (from the initial network's task instances).

The directions are tried in stages, each with a method budget: bottom-up (``bottom_up_limit``),
then top-down (``top_down_limit``), then bottom-up again with the whole ``max_methods``.  Each
explodes on its own pattern (measured on IPC 2020): bottom-up on a method whose subtasks share
no variables, so its join is the cross product of their instances (Minecraft's ``buildhouse``
over six locations: 80**6 rows) while the initial network fixes every argument; top-down on
variables that only compound subtasks bind, which it enumerates over their types, level after
level (Freecell: 2,352 bindings per ``ACHIEVE-CELLSPACE4`` instance) while bottom-up, bound
by the subtasks' ground instances, stays at 146,000.  A join stops as soon as it has more rows
than the stage's budget (:class:`~.core.JoinOverflow`), so a stage that fails costs its
budget, never the cross product it would have built.

Soundness and completeness, for the HTN semantics (a solution is a decomposition of the
initial network into applicable primitives):

* bottom-up keeps exactly the bindings whose subtasks all have ground instances (actions
  reachable in the delete relaxation, compound tasks with a method found so far, to the
  least fixpoint), whose positive static preconditions hold (joined) and whose other static
  conjuncts do not simplify to false: a method outside is never applicable or never refinable;
* top-down keeps every binding of a method for a task instance the initial network reaches
  that agrees with the static and reachable facts and the action subtasks; what it keeps and
  cannot refine, the pruning's bottom-up pass removes;
* the bottom-up result is then cut to the methods of task instances reachable from the
  initial network (:func:`_from_top`): a decomposition applies methods only to instances
  that the initial network or an applied method's network contains.  The cut is closed: a
  kept instance keeps all its methods, and their compound subtasks have methods (bottom-up).

So each stage yields the same model after pruning; the stages only change the cost.  Split
methods (:mod:`.split`) are grounded like any other, their original compiled but never joined;
a ground outer method with a ground part method of its part task instance is one ground
instance of the original, so the argument above carries over."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from ... import ast
from ...ast import key
from ..limits import Limits
from .core import CTerm, JoinOverflow, _Grounder, _Literal, _Relation
from .formulas import _formula_vars, _Instantiator, _positive_atoms
from .model import GF, TOP_NAME, GroundError
from .split import Placed, Split, split_method

if TYPE_CHECKING:
    from dataclasses import dataclass
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ...frozen import dataclass


def _network_preds(
    net: ast.TaskNetwork, where: str, limits: Limits | None = None
) -> tuple[list[int], tuple[frozenset[int], ...] | None]:
    """The order to list a network's subtasks in, and their predecessor sets in that order
    (``None`` when the network is totally ordered in that order)."""
    subs = net.subtasks
    n = len(subs)
    if net.ordered or n <= 1:
        return list(range(n)), None
    ids: dict[str, int] = {}
    for i, s in enumerate(subs):
        if s.id is not None:
            ids[key(s.id)] = i
    closure: list[set[int]] = [set() for _ in range(n)]
    for o in net.ordering:
        b, a = ids.get(key(o.before)), ids.get(key(o.after))
        if b is None or a is None:
            missing = o.before if b is None else o.after
            raise GroundError(
                f"ordering names an unknown subtask id {missing!r} in {where}", o.span
            )
        closure[a].add(b)
    changed = True
    while changed:
        changed = False
        for i in range(n):
            if limits is not None:
                limits.step()
            extra: set[int] = set()
            for j in closure[i]:
                extra |= closure[j]
            if not extra <= closure[i]:
                closure[i] |= extra
                changed = True
    if any(i in closure[i] for i in range(n)):
        raise GroundError(f"the ordering of {where} is cyclic", net.span)
    # a topological order, stable in source order
    order = sorted(range(n), key=lambda i: (len(closure[i]), i))
    if sorted(len(c) for c in closure) == list(range(n)):
        return order, None  # a total order
    pos = {old: new for new, old in enumerate(order)}
    return order, tuple(frozenset(pos[j] for j in closure[i]) for i in order)


_TASK_REL = "\x00task:"
_ACTION_REL = "\x00action:"

RawMethod = tuple[int, tuple[int, ...], GF]  # (lifted method index, binding, precondition)


#: a join of a stage with a budget of ``n`` methods may look at ``VISITS * n`` relation rows
#: (a method whose subtasks share few variables explores millions of partial bindings that
#: its last literals reject: Minecraft-Regular's ``build-house-1``, 2.7 million for 140,000)
VISITS = 8


class _TooMany(Exception):
    pass


@dataclass(slots=True)
class _LM:
    """A lifted method compiled for joins."""

    m: ast.Method
    var_keys: list[str]
    domains: list[tuple[int, ...]]
    literals: list[_Literal]
    head: tuple[CTerm, ...]
    sub_terms: list[tuple[str, tuple[CTerm, ...]]]
    preds: tuple[frozenset[int], ...] | None
    compound: set[str]
    pre: Callable[[tuple[int, ...]], GF]
    cons: Callable[[tuple[int, ...]], bool] | None
    #: False for an original method that is grounded split (:mod:`.split`): compiled for
    #: :func:`~.split.inline`, never joined itself
    joined: bool = True


def _row(terms: tuple[CTerm, ...], b: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(b[t[1]] if t[0] == "v" else t[1] for t in terms)


def _bottom_up(
    g: _Grounder, lms: list[_LM], rels: dict[str, _Relation], limit: int
) -> list[RawMethod]:
    """Methods whose subtasks all have instances, to a fixpoint over the compound tasks; then
    the initial network over the instances found.  Raises _TooMany beyond ``limit``."""
    raw: list[RawMethod] = []
    seen_bindings: list[set[tuple[int, ...]]] = [set() for _ in lms]
    changed_tasks: set[str] | None = None
    domain_lms = lms[:-1]
    while True:
        new_tasks: set[str] = set()
        for li, lm in enumerate(domain_lms):
            if not lm.joined:
                continue
            if changed_tasks is not None and not (lm.compound & changed_tasks):
                continue
            seen = seen_bindings[li]
            pre_fn, cons_fn = lm.pre, lm.cons
            tk = key(lm.m.task)
            head_rel = rels[_TASK_REL + tk]
            try:
                rows = g.join(
                    lm.domains, lm.literals, rels, max_rows=limit, max_visits=VISITS * limit
                )
            except JoinOverflow:
                raise _TooMany from None
            for b in rows:
                if b in seen:
                    continue
                seen.add(b)
                g.limits.step()
                pre_gf = pre_fn(b)
                if pre_gf is False or (cons_fn is not None and cons_fn(b)):
                    continue
                raw.append((li, b, pre_gf))
                if len(raw) > limit:
                    raise _TooMany
                if head_rel.add(_row(lm.head, b)):
                    new_tasks.add(tk)
        if not new_tasks:
            break
        changed_tasks = new_tasks
    top_li = len(lms) - 1
    top = lms[top_li]
    try:
        rows = g.join(top.domains, top.literals, rels, max_rows=limit)
    except JoinOverflow:
        raise _TooMany from None
    for b in rows:
        if top.cons is None or not top.cons(b):
            raw.append((top_li, b, True))
    return _from_top(g, lms, raw)


def _from_top(g: _Grounder, lms: list[_LM], raw: list[RawMethod]) -> list[RawMethod]:
    """The bottom-up methods that decompose a task instance reachable from the initial
    network, in their original order.  Sound: a decomposition only ever applies methods to
    task instances that the initial network or an applied method's network contains, so a
    method of an unreachable instance is in no decomposition.  Done on the raw tuples, before
    the model is built, so a bottom-up pass that reaches far more than the initial network
    needs (every instance of a recursive task over every argument) costs no ground objects."""
    top_li = len(lms) - 1
    by_head: dict[tuple[str, tuple[int, ...]], list[int]] = {}
    todo: list[int] = []
    for ri, (li, b, _) in enumerate(raw):
        g.limits.step()
        if li == top_li:
            todo.append(ri)
        else:
            lm = lms[li]
            by_head.setdefault((key(lm.m.task), _row(lm.head, b)), []).append(ri)
    keep = [False] * len(raw)
    for ri in todo:
        keep[ri] = True
    seen: set[tuple[str, tuple[int, ...]]] = set()
    while todo:
        li, b, _ = raw[todo.pop()]
        for k, terms in lms[li].sub_terms:
            g.limits.step()
            if k not in g.tasks:
                continue
            inst = (k, _row(terms, b))
            if inst in seen:
                continue
            seen.add(inst)
            for ri in by_head.get(inst, ()):
                keep[ri] = True
                todo.append(ri)
    return [r for r, k in zip(raw, keep, strict=True) if k]


def _top_down(
    g: _Grounder, lms: list[_LM], rels: dict[str, _Relation], limit: int
) -> list[RawMethod]:
    """Methods reachable from the initial network: each needed task instance binds its methods'
    head variables; the other variables are joined against the preconditions and the action
    subtasks, and enumerated over their types where nothing constrains them.  Unrefinable
    instances are removed later by the bottom-up pass of the pruning."""
    raw: list[RawMethod] = []
    by_task: dict[str, list[int]] = {}
    for li, lm in enumerate(lms[:-1]):
        if lm.joined:
            by_task.setdefault(key(lm.m.task), []).append(li)
    local = [[lit for lit in lm.literals if not lit.rel.startswith(_TASK_REL)] for lm in lms]
    seen: set[tuple[str, tuple[int, ...]]] = set()
    todo: list[tuple[str, tuple[int, ...]]] = []

    def emit(li: int, b: tuple[int, ...], pre_gf: GF) -> None:
        raw.append((li, b, pre_gf))
        if len(raw) > limit:
            raise _TooMany
        for k, terms in lms[li].sub_terms:
            if k in g.tasks:
                inst = (k, _row(terms, b))
                if inst not in seen:
                    seen.add(inst)
                    todo.append(inst)

    top_li = len(lms) - 1
    top = lms[top_li]
    try:
        rows = g.join(top.domains, local[top_li], rels, max_rows=limit)
    except JoinOverflow:
        raise _TooMany from None
    for b in rows:
        if top.cons is None or not top.cons(b):
            emit(top_li, b, True)
    while todo:
        k, args = todo.pop()
        for li in by_task.get(k, ()):
            lm = lms[li]
            bound = [-1] * len(lm.domains)
            ok = True
            for t, v in zip(lm.head, args, strict=True):
                if t[0] == "c":
                    ok = ok and t[1] == v
                elif bound[t[1]] < 0:
                    bound[t[1]] = v
                else:
                    ok = ok and bound[t[1]] == v
            if not ok:
                continue
            try:
                rows = g.join(lm.domains, local[li], rels, bound, max_rows=limit - len(raw))
            except JoinOverflow:
                raise _TooMany from None
            for b in rows:
                g.limits.step()
                pre_gf = lm.pre(b)
                if pre_gf is False or (lm.cons is not None and lm.cons(b)):
                    continue
                emit(li, b, pre_gf)
    return raw




def top_method(problem: ast.Problem) -> ast.Method:
    """The initial network as the one method of the artificial top task."""
    assert problem.htn is not None
    return ast.Method(
        name=TOP_NAME,
        parameters=problem.htn.parameters,
        task=TOP_NAME,
        task_args=(),
        network=problem.htn.network,
    )


def _splits(
    g: _Grounder, methods_src: list[ast.Method], top: ast.Method
) -> dict[int, Split]:
    """The methods to ground split (:mod:`.split`), by position: none unless every network,
    the initial one too, is totally ordered.  Registers the part tasks."""
    for m in [*methods_src, top]:
        where = "the initial task network" if m is top else f"method {m.name}"
        if _network_preds(m.network, where, g.limits)[1] is not None:
            return {}
    out: dict[int, Split] = {}
    for i, m in enumerate(methods_src):
        g.limits.step()
        sp = split_method(m, i)
        if sp is not None and key(sp.task.name) not in g.tasks:
            g.tasks[key(sp.task.name)] = sp.task
            out[i] = sp
    return out


def lift_methods(
    g: _Grounder,
    inst: _Instantiator,
    domain: ast.Domain,
    problem: ast.Problem,
    split: bool = False,
) -> tuple[list[_LM], bool, list[Placed]]:
    """The domain's methods and then the top method, compiled for joins; whether every
    network is totally ordered; and, with ``split``, the methods grounded split (each original
    comes between its part and its outer method).  Raises :class:`GroundError` on undeclared
    names and arities."""
    assert problem.htn is not None
    limits = g.limits
    top = top_method(problem)
    methods_src: list[ast.Method] = list(domain.methods)
    for m in methods_src:
        if key(m.task) not in g.tasks:
            raise GroundError(
                f"method {m.name} decomposes the undeclared task {m.task!r}", m.task_span or m.span
            )
    for st in (*problem.htn.network.subtasks, *(s for m in methods_src for s in m.subtasks)):
        limits.step()
        k = key(st.task)
        if k not in g.tasks and k not in g.actions:
            raise GroundError(
                f"subtask ({st.task} ...) names neither a task nor an action", st.span
            )

    splits = _splits(g, methods_src, top) if split else {}
    queue: list[ast.Method] = []
    for i, m in enumerate(methods_src):
        sp = splits.get(i)
        # the part method before the others, so that bottom-up its task instances exist when
        # the outer method is joined, in the round the original would have been (the ground
        # methods keep about the original's order, which the searches break ties by)
        queue += [m] if sp is None else [sp.part, m, sp.outer]
    by_outer = {id(sp.outer): sp for sp in splits.values()}
    lms: list[_LM] = []
    placed: list[Placed] = []
    total_order = True
    for m in [*queue, top]:
        where = "the initial task network" if m is top else f"method {m.name}"
        var_keys = [key(p.name) for p in m.parameters]
        vindex = {k: i for i, k in enumerate(var_keys)}
        domains = [g.domain_of(p.type) for p in m.parameters]
        head: tuple[CTerm, ...] = ()
        if m is not top:
            t = g.tasks[key(m.task)]
            if len(m.task_args) != len(t.parameters):
                raise GroundError(
                    f"method {m.name}: task {t.name} takes {len(t.parameters)} arguments, "
                    f"got {len(m.task_args)}",
                    m.task_span or m.span,
                )
            # a head variable must also admit the task parameter's type
            head = g.compile_terms(m.task_args, vindex, where)
            for ct, tp in zip(head, t.parameters, strict=True):
                if ct[0] == "v":
                    allowed = set(g.domain_of(tp.type))
                    domains[ct[1]] = tuple(o for o in domains[ct[1]] if o in allowed)
        mlits: list[_Literal] = []
        sub_terms: list[tuple[str, tuple[CTerm, ...]]] = []
        compound: set[str] = set()
        for st in m.network.subtasks:
            limits.step()
            k = key(st.task)
            decl = g.tasks.get(k) or g.actions.get(k)
            assert decl is not None
            if len(st.args) != len(decl.parameters):
                raise GroundError(
                    f"{where}: subtask {st.task} takes {len(decl.parameters)} arguments, "
                    f"got {len(st.args)}",
                    st.span,
                )
            terms = g.compile_terms(st.args, vindex, where)
            sub_terms.append((k, terms))
            # subtask relations live apart from predicates (a task may share a predicate's name)
            mlits.append(_Literal((_TASK_REL if k in g.tasks else _ACTION_REL) + k, terms))
            if k in g.tasks:
                compound.add(k)
        for patom in _positive_atoms(m.precondition):
            mlits.append(
                _Literal(key(patom.predicate), g.compile_terms(patom.args, vindex, where))
            )
        order, preds = _network_preds(m.network, where, limits)
        sub_terms = [sub_terms[i] for i in order]
        total_order = total_order and preds is None
        # a variable used nowhere only needs its type to be non-empty: one witness suffices
        used = _formula_vars(m.precondition) | _formula_vars(m.network.constraints)
        used |= {key(t.name) for t in m.task_args if isinstance(t, ast.Var)}
        used |= {key(t.name) for st in m.network.subtasks for t in st.args if isinstance(t, ast.Var)}
        for idx, vk in enumerate(var_keys):
            if vk not in used and vindex[vk] == idx:
                domains[idx] = domains[idx][:1]
        # positive static conjuncts are joined exactly, so every binding satisfies them
        pre_rest = [
            c
            for c in ast.conjuncts(m.precondition)
            if not (isinstance(c, ast.Atom) and key(c.predicate) not in g.fluent_preds)
        ]
        pre_fn = inst.compile(
            ast.And(tuple(pre_rest)) if m.precondition is not None else None,
            vindex,
            len(var_keys),
            where,
        )
        cons_fn = inst.compile_constraints(m, vindex, where)
        lms.append(
            _LM(m, var_keys, domains, mlits, head, sub_terms, preds, compound, pre_fn, cons_fn)
        )
        sp = by_outer.get(id(m))
        if sp is not None:
            part, whole, outer = lms[-3:]
            whole.joined = False
            # the original's domains hold what its head's task types allow
            outer.domains = [whole.domains[i] for i in sp.outer_vars]
            part.domains = [whole.domains[i] for i in sp.part_vars]
            n = len(lms)
            placed.append(Placed(sp, n - 2, n - 1, n - 3))
    return lms, total_order, placed



def ground_methods(
    g: _Grounder,
    lms: list[_LM],
    facts: dict[str, _Relation],
    action_relations: dict[str, _Relation],
    max_methods: int,
    bottom_up_limit: int,
    top_down_limit: int,
    first_stage: int = 0,
) -> tuple[list[RawMethod], str, int]:
    """The raw method instances, the direction that produced them and its stage: bottom-up up
    to ``bottom_up_limit`` methods (stage 0); beyond, top-down up to ``top_down_limit``
    (stage 1); beyond that too, bottom-up again up to ``max_methods`` (stage 2).  Either
    direction alone is complete (what the other would exclude, the pruning removes), so the
    order only decides the cost: a bottom-up pass explodes where a task has many parameters of
    which the initial network fixes most (a cross product of independent subtask instances), a
    top-down pass where methods have variables that only compound subtasks bind (enumerated
    over their types).  ``first_stage`` skips the stages before it."""
    rels: dict[str, _Relation] = dict(facts)
    rels.update({_ACTION_REL + k: rel for k, rel in action_relations.items()})
    for k in g.tasks:
        rels[_TASK_REL + k] = _Relation()
    if first_stage <= 0:
        try:
            return _bottom_up(g, lms, rels, min(max_methods, bottom_up_limit)), "bottom-up", 0
        except _TooMany:
            pass
        for k in g.tasks:  # the bottom-up pass filled them
            rels[_TASK_REL + k] = _Relation()
    if first_stage <= 1:
        try:
            return _top_down(g, lms, rels, min(max_methods, top_down_limit)), "top-down", 1
        except _TooMany:
            if top_down_limit >= max_methods:
                raise GroundError(_too_many(max_methods)) from None
    try:
        return _bottom_up(g, lms, rels, max_methods), "bottom-up", 2
    except _TooMany:
        raise GroundError(_too_many(max_methods)) from None


def _too_many(limit: int) -> str:
    return f"grounding produced more than {limit} methods; the domain is too large to ground"
