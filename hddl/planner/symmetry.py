"""Object symmetries of a ground model: canonical codes of search nodes, and the goal's orbit.

A renaming of objects that keeps their types, the domain constants and the static facts maps
the lifted domain onto itself, so two search nodes (state and task network) that are renamings
of each other have renamed successors.  A search that keeps one node per *code* -- the node
with its objects relabelled by colour refinement and individualisation -- therefore still
meets every reachable class of nodes.  Codes are sound, not necessarily canonical: equal codes
always mean the nodes are renamings of each other (the code spells the relabelled node out), so
merging them loses nothing; a renaming the refinement does not see only costs a duplicate.

The goal, which names objects, is not symmetric.  What such a search can decide is whether
some renaming of the goal is reachable: the goal's positive facts (and its negative facts over
matched objects) embedded into a state by a type- and constant-preserving injective map.  If
no reachable class admits one, the goal itself is unreachable (:meth:`Symmetry.goal_orbit`).
Reachability pruning during grounding does not break this: pruning only removes what no
reachable node can use, and the search only expands nodes it reached.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..ast import key
from .grounding import GroundModel

__all__ = ["Symmetry"]

Atom = tuple[int, tuple[int, ...]]

#: earlier methods a method is compared with (per argument colours) when dropping renamings
MAX_REPS = 2
#: backtracking steps the goal-orbit test may take before it answers "maybe" (sound)
MATCH_BUDGET = 20_000


def _bits(state: int) -> list[int]:
    out: list[int] = []
    while state:
        low = state & -state
        out.append(low.bit_length() - 1)
        state ^= low
    return out


def _refine(colors: list[int], atoms: Sequence[Atom], n: int) -> list[int]:
    """Colour refinement: split colours by the multiset of (predicate, position, colours of
    the fact) an object occurs in, until stable.  Colours stay ranks 0..k-1 in a canonical
    order, the old colour the first key, so refinement never reorders existing cells."""
    k = len(set(colors))
    while True:
        sig: list[list[tuple[int, int, tuple[int, ...]]]] = [[] for _ in range(n)]
        for p, args in atoms:
            cs = tuple([colors[a] for a in args])
            for pos, a in enumerate(args):
                sig[a].append((p, pos, cs))
        keys = [(colors[i], tuple(sorted(sig[i]))) for i in range(n)]
        order = sorted(set(keys))
        if len(order) == k:
            return colors
        rank = {kk: r for r, kk in enumerate(order)}
        colors = [rank[kk] for kk in keys]
        k = len(order)


def _normalise(colors: list[int]) -> list[int]:
    rank = {c: r for r, c in enumerate(sorted(set(colors)))}
    return [rank[c] for c in colors]


class Symmetry:
    """Codes for (state, network) pairs of ``model`` and the relaxed goal test.

    ``trivial`` is True when the static structure already tells every object apart (no
    renaming but the identity keeps it), so orbit search would gain nothing.

    ``fix_goal=True`` keeps only the renamings that also map the goal onto itself (its facts
    become static pseudo-facts of their own): fewer merges, but the goal then holds in a node
    exactly when it holds in every node of its class, so an orbit search over these codes is
    complete -- it solves or proves unsolvable, never gives up on a renamed goal
    (:attr:`exact`).  Only for goals that are conjunctions of literals (``ValueError``
    otherwise).
    """

    def __init__(self, model: GroundModel, *, fix_goal: bool = False) -> None:
        st = model.structure
        if st is None:
            raise ValueError("the ground model carries no structure")
        if fix_goal and model.goal_extra:
            raise ValueError("the goal is not a conjunction of literals")
        #: the goal holds in a node exactly when it holds in every renaming the codes merge
        self.exact = fix_goal
        self.n = n = len(st.objects)
        preds = sorted({p for p, _ in st.atoms} | {p for p, _ in st.static})
        pid = {p: i for i, p in enumerate(preds)}
        self.atoms: list[Atom] = [(pid[p], args) for p, args in st.atoms]
        self.static: list[Atom] = [(pid[p], args) for p, args in st.static]
        if fix_goal:
            # goal facts as static facts of pseudo-predicates after the real ones (positive,
            # then negative), so renamings must keep them
            k = len(preds)
            self.static += [(k + self.atoms[b][0], self.atoms[b][1]) for b in _bits(model.goal_pos)]
            self.static += [(2 * k + self.atoms[b][0], self.atoms[b][1]) for b in _bits(model.goal_neg)]
            self.static.sort()
            preds = preds + [f"goal+{p}" for p in preds] + [f"goal-{p}" for p in preds]
        # network elements become pseudo-facts: their position and name, over their arguments
        names: dict[str, int] = {}
        self.task_atom: list[tuple[int, tuple[int, ...]]] = []
        items = [(a.name, a.args) for a in model.actions] + [(t.name, t.args) for t in model.tasks]
        for name, args in items:
            nid = names.setdefault(key(name), len(names))
            self.task_atom.append((nid, tuple(st.index[key(x)] for x in args)))
        self.n_names = max(1, len(names))
        self.net_base = len(preds)
        self.base = _refine(_normalise(list(st.object_class)), self.static, n)
        self.trivial = len(set(self.base)) == n
        self.classes = st.object_class
        self.index = st.index
        self._margs: dict[int, tuple[int, ...] | None] = {}
        self._static_ids: dict[tuple[Atom, ...], int] = {}
        # the goal: positive atoms in an order where each shares objects with earlier ones
        pos = [self.atoms[b] for b in _bits(model.goal_pos)]
        self.goal_neg = [self.atoms[b] for b in _bits(model.goal_neg)]
        ordered: list[Atom] = []
        seen: set[int] = set()
        rest = sorted(pos, key=lambda a: (-len(a[1]), a))
        while rest:
            best = max(range(len(rest)), key=lambda i: (len(seen & set(rest[i][1])), -i))
            a = rest.pop(best)
            ordered.append(a)
            seen |= set(a[1])
        self.goal_pos = ordered
        self.static_index: dict[int, set[tuple[int, ...]]] = {}
        for sp, sa in self.static:
            self.static_index.setdefault(sp, set()).add(sa)

    def _dyn(self, state: int, net: Sequence[int]) -> list[Atom]:
        """The node as facts: the state's, and the network's elements as pseudo-facts of their
        position and name."""
        dyn = [self.atoms[b] for b in _bits(state)]
        base = self.net_base
        k = self.n_names
        for i, t in enumerate(net):
            nid, args = self.task_atom[t]
            dyn.append((base + i * k + nid, args))
        return dyn

    def distinct_methods(
        self,
        model: GroundModel,
        state: int,
        net: Sequence[int],
        methods: Sequence[tuple[int, tuple[int, ...]]],
    ) -> Sequence[tuple[int, tuple[int, ...]]]:
        """The methods of the head of the node ``(state, net)`` without those that a renaming
        fixing the node maps from an earlier one: their successors are renamings of that one's
        (the same codes), so a search merging by code loses nothing by skipping them.

        A method is dropped only for a renaming that is checked: the permutation taking an
        earlier method's arguments to its own (the same lifted method; objects of the same
        class), completed on the objects involved, must map the node's facts, the static facts
        (the goal's too under :attr:`exact`) and the network onto themselves.  Candidates are
        the earlier methods with the same argument colours under colour refinement of the node;
        a node whose colours tell all objects apart has no renaming but the identity and keeps
        every method.  ``methods`` itself is returned when nothing is dropped.
        """
        n = self.n
        dyn = self._dyn(state, net)
        colors = _refine(self.base, dyn, n)
        if len(set(colors)) == n:
            return methods
        facts = set(dyn)
        facts.update(self.static)
        touching: dict[int, list[Atom]] = {}
        for atom in facts:
            for a in set(atom[1]):
                touching.setdefault(a, []).append(atom)
        cls = self.classes
        reps: dict[tuple[object, ...], list[tuple[int, ...]]] = {}
        kept: list[tuple[int, tuple[int, ...]]] = []
        for item in methods:
            args = self._method_args(model, item[0])
            if args is None:
                kept.append(item)
                continue
            sig = (model.methods[item[0]].name, tuple([colors[a] for a in args]))
            group = reps.setdefault(sig, [])
            if any(self._renames(r, args, facts, touching, cls, colors) for r in group[:MAX_REPS]):
                continue
            group.append(args)
            kept.append(item)
        return methods if len(kept) == len(methods) else kept

    def _method_args(self, model: GroundModel, mi: int) -> tuple[int, ...] | None:
        got = self._margs.get(mi, False)
        if got is False:
            index = self.index
            names = [key(a) for a in model.methods[mi].args]
            got = tuple(index[x] for x in names) if all(x in index for x in names) else None
            self._margs[mi] = got
        return got  # type: ignore[return-value]

    @staticmethod
    def _renames(
        one: tuple[int, ...],
        two: tuple[int, ...],
        facts: set[Atom],
        touching: dict[int, list[Atom]],
        cls: Sequence[int],
        colors: Sequence[int],
    ) -> bool:
        """True when the permutation taking ``one`` to ``two`` position by position (completed
        on the objects involved) keeps the classes and maps ``facts`` onto themselves."""
        perm: dict[int, int] = {}
        inv: dict[int, int] = {}
        for x, y in zip(one, two, strict=True):
            if perm.setdefault(x, y) != y or inv.setdefault(y, x) != x:
                return False
        # close the partial injection into a permutation of the objects it touches
        heads = sorted(set(inv) - set(perm))  # images that have no image yet
        tails = sorted(set(perm) - set(inv))  # sources that are nobody's image yet
        for y, x in zip(heads, tails, strict=True):
            perm[y] = x
        for x, y in perm.items():
            if cls[x] != cls[y] or colors[x] != colors[y]:
                # a renaming keeps classes and (refinement being invariant) refined colours
                return False
        moved = [x for x, y in perm.items() if x != y]
        seen: set[Atom] = set()
        for x in moved:
            for atom in touching.get(x, ()):
                if atom in seen:
                    continue
                seen.add(atom)
                image = (atom[0], tuple([perm.get(a, a) for a in atom[1]]))
                if image not in facts:
                    return False
        return True

    def code(self, state: int, net: Sequence[int]) -> object:
        """A code of the node: equal codes mean the nodes are renamings of each other."""
        n = self.n
        dyn = self._dyn(state, net)
        colors = _refine(self.base, dyn, n)
        while True:
            k_colors = len(set(colors))
            if k_colors == n:
                break
            # individualise the first object of the first non-singleton cell
            counts = [0] * k_colors
            for c in colors:
                counts[c] += 1
            cell = next(c for c in range(k_colors) if counts[c] > 1)
            chosen = colors.index(cell)
            colors = [
                c + 1 if c > cell or (c == cell and i != chosen) else c
                for i, c in enumerate(colors)
            ]
            colors = _refine(colors, dyn, n)
        d = tuple(sorted((p, tuple([colors[a] for a in args])) for p, args in dyn))
        if not self.static:
            return d
        s = tuple(sorted((p, tuple([colors[a] for a in args])) for p, args in self.static))
        sid = self._static_ids.setdefault(s, len(self._static_ids))
        return d, sid

    def goal_orbit(self, state: int) -> bool:
        """True unless no renaming of the goal (types and constants kept) holds in ``state``:
        its positive facts map injectively into the state's facts, and no negative fact over
        mapped objects holds.  Formula parts of the goal are ignored (a weaker test, so a
        False stays sound); past :data:`MATCH_BUDGET` steps the answer is True.  With
        :attr:`exact` codes the question does not arise (a renaming the codes merge keeps
        the goal): False."""
        if self.exact:
            return False
        index: dict[int, set[tuple[int, ...]]] = {p: set(r) for p, r in self.static_index.items()}
        for b in _bits(state):
            pb, ab = self.atoms[b]
            index.setdefault(pb, set()).add(ab)
        goal = self.goal_pos
        cls = self.classes
        assign: dict[int, int] = {}
        used: set[int] = set()
        steps = 0

        def negatives_ok() -> bool:
            for p, args in self.goal_neg:
                if all(a in assign for a in args) and tuple(
                    assign[a] for a in args
                ) in index.get(p, ()):
                    return False
            return True

        def rec(i: int) -> bool:
            nonlocal steps
            if i == len(goal):
                return negatives_ok()
            p, args = goal[i]
            for row in sorted(index.get(p, ())):
                steps += 1
                if steps > MATCH_BUDGET:
                    return True
                new: list[int] = []
                ok = True
                for g, o in zip(args, row, strict=True):
                    a = assign.get(g)
                    if a is None:
                        if o in used or cls[g] != cls[o]:
                            ok = False
                            break
                        assign[g] = o
                        used.add(o)
                        new.append(g)
                    elif a != o:
                        ok = False
                        break
                if ok and rec(i + 1):  # noqa: F821 (deleted after the match)
                    return True
                for g in new:
                    used.discard(assign.pop(g))
            return False

        try:
            return rec(0)
        finally:
            del rec  # a self-referencing closure: free it without the cyclic GC
