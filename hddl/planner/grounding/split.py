"""Method splitting: a method's *local choice* grounded apart from the rest of the method.

A variable that a method's head, its later subtasks and its constraints never mention, only its
precondition and its first subtask, is a local choice: Childsnack's ``m1_serve`` picks a bread
and a content portion only to make the sandwich its first subtask makes; Minecraft's
``find-way-change-dir`` picks the player's position only to walk from it.  Grounded as it
stands, such a method has one instance per combination of the choice with everything else
(``80 x 80 x 6`` methods per goal in Minecraft-Player, millions in all).  Split, the choice
becomes the method of a new task, ``__part<i>_<method>``, over the variables the choice shares
with the rest: the *outer* method keeps the head, the rest of the precondition and the later
subtasks, and has that task as its first subtask; the *part* method has the choice's
precondition conjuncts and the first subtask.  The instances then add up instead of multiply.

Equivalence (only for totally ordered models, where nothing runs between a method's
precondition and its first subtask): the outer method's hidden precondition action, the part
method's hidden precondition action and the first subtask run back to back, and hidden actions
change nothing, so they check the whole precondition in the state the original method would
have checked it in.  A ground outer method and a ground part method for its task instance
together are exactly one ground instance of the original method, whose variables are the
union of theirs; every ground instance of the original arises so.  With task insertion
(:mod:`..augment`) or partial orders, other actions could run between the two checks, so
there is no splitting there.

After grounding, :func:`inline` joins the parts back where that costs nothing (a part task
instance with one method, or with one user): the result is then the ground method the
original method would have given; and when splitting does not halve the methods, the grounder
grounds unsplit again, so a domain without a real choice keeps its model (and the method order
the searches break ties by).  Plans never show the part tasks (:func:`is_part`); their subtasks are
spliced into the outer method's decomposition.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ... import ast
from ...ast import key
from .formulas import _formula_vars

if TYPE_CHECKING:
    from dataclasses import dataclass

    from .methods import _LM, RawMethod
else:  # the same classes, their methods compiled once for all (see hddl.frozen)
    from ...frozen import dataclass

#: the name prefix of the tasks :func:`split_method` introduces (not an HDDL identifier, so it
#: never meets a user's name)
PART_PREFIX = "__part"


def is_part(task_name: str) -> bool:
    """Whether a ground task is a split-off part (left out of plans).

    >>> is_part("__part3_m1_serve"), is_part("serve")
    (True, False)
    """
    return task_name.startswith(PART_PREFIX)


@dataclass(slots=True)
class Split:
    """One method split in two: the original (compiled, never joined), the outer method, the
    part method and its task, and where their variables sit among the original's."""

    whole: ast.Method
    outer: ast.Method
    part: ast.Method
    task: ast.Task
    #: index among the original's parameters of each outer / part parameter
    outer_vars: tuple[int, ...]
    part_vars: tuple[int, ...]


def _vars(terms: tuple[ast.Term, ...]) -> set[str]:
    return {key(t.name) for t in terms if isinstance(t, ast.Var)}


def split_method(m: ast.Method, index: int) -> Split | None:
    """The split of ``m`` (see the module docstring), or None when it has no local choice.
    ``m`` must be totally ordered in source order (``network.ordered`` or one subtask)."""
    net = m.network
    if not (net.ordered or len(net.subtasks) <= 1) or net.causal_links:
        return None
    params = [key(p.name) for p in m.parameters]
    if len(set(params)) != len(params):
        return None
    subs = net.subtasks
    elsewhere = _vars(m.task_args) | _formula_vars(net.constraints)
    for st in subs[1:]:
        elsewhere |= _vars(st.args)
    first = _vars(subs[0].args) if subs else set()
    conj = ast.conjuncts(m.precondition)
    conj_vars = [_formula_vars(c) for c in conj]
    mentioned = first.union(*conj_vars)
    choice = {v for v in params if v not in elsewhere and v in mentioned}
    if not choice:
        return None
    with_first = bool(first & choice)
    moved = [c for c, cv in zip(conj, conj_vars, strict=True) if cv & choice]
    kept = [c for c, cv in zip(conj, conj_vars, strict=True) if not cv & choice]
    part_set = set(choice)
    if with_first:
        part_set |= first
    for c in moved:
        part_set |= _formula_vars(c)
    part_vars = tuple(i for i, v in enumerate(params) if v in part_set)
    shared = tuple(i for i in part_vars if params[i] not in choice)
    outer_vars = tuple(i for i, v in enumerate(params) if v not in choice)
    task = ast.Task(
        name=f"{PART_PREFIX}{index}_{m.name}",
        parameters=tuple(m.parameters[i] for i in shared),
        span=m.span,
    )
    head = tuple(ast.Var(m.parameters[i].name) for i in shared)
    call = ast.Subtask(task.name, head, span=m.span)
    rest = subs[1:] if with_first else subs
    outer = ast.Method(
        name=m.name,
        parameters=tuple(m.parameters[i] for i in outer_vars),
        task=m.task,
        task_args=m.task_args,
        network=ast.TaskNetwork((call, *rest), constraints=net.constraints, ordered=True),
        precondition=ast.And(tuple(kept)) if kept else None,
        span=m.span,
        task_span=m.task_span,
    )
    part = ast.Method(
        name=m.name,
        parameters=tuple(m.parameters[i] for i in part_vars),
        task=task.name,
        task_args=head,
        network=ast.TaskNetwork(subs[:1] if with_first else (), ordered=True),
        precondition=ast.And(tuple(moved)) if moved else None,
        span=m.span,
        task_span=m.task_span,
    )
    return Split(m, outer, part, task, outer_vars, part_vars)


@dataclass(slots=True)
class Placed:
    """A split's methods by their index in the compiled method list."""

    split: Split
    whole: int
    outer: int
    part: int


def _row(terms: tuple[tuple[str, int], ...], b: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(b[t[1]] if t[0] == "v" else t[1] for t in terms)


def inline(lms: list[_LM], placed: list[Placed], raw: list[RawMethod]) -> list[RawMethod]:
    """Join outer and part instances back into instances of the original method where that
    adds no method (a part task instance with one method or one user); drop outer instances
    whose part task instance has no method.  The rest stays split."""
    if not placed:
        return raw
    role: dict[int, tuple[str, Placed]] = {}
    for pl in placed:
        role[pl.outer] = ("outer", pl)
        role[pl.part] = ("part", pl)
    parts: dict[tuple[int, tuple[int, ...]], list[tuple[int, ...]]] = {}
    users: dict[tuple[int, tuple[int, ...]], int] = {}
    for li, b, _ in raw:
        r = role.get(li)
        if r is None:
            continue
        pl = r[1]
        if r[0] == "part":
            parts.setdefault((pl.part, _row(lms[li].head, b)), []).append(b)
        else:
            k = (pl.part, _row(lms[li].sub_terms[0][1], b))
            users[k] = users.get(k, 0) + 1

    def joined(k: tuple[int, tuple[int, ...]]) -> bool:
        n, u = len(parts.get(k, ())), users.get(k, 0)
        return (u - 1) * (n - 1) <= 1

    out: list[RawMethod] = []
    for li, b, pre in raw:
        r = role.get(li)
        if r is None:
            out.append((li, b, pre))
            continue
        pl = r[1]
        if r[0] == "part":
            if not joined((pl.part, _row(lms[li].head, b))):
                out.append((li, b, pre))
            continue
        k = (pl.part, _row(lms[li].sub_terms[0][1], b))
        found = parts.get(k)
        if not found:
            continue  # the part task instance has no method: the outer one is unrefinable
        if not joined(k):
            out.append((li, b, pre))
            continue
        whole = lms[pl.whole]
        sp = pl.split
        for bp in found:
            full = [-1] * len(whole.var_keys)
            for j, wi in enumerate(sp.outer_vars):
                full[wi] = b[j]
            for j, wi in enumerate(sp.part_vars):
                full[wi] = bp[j]
            fb = tuple(full)
            wpre = whole.pre(fb)
            if wpre is False or (whole.cons is not None and whole.cons(fb)):
                continue
            out.append((pl.whole, fb, wpre))
    return out
