"""A tight LALR loop over Lark's own parse table, for input that parses.

Lark's driver (``ParserState.feed_token``) is the parser of record; its per-token cost — a
generator step, a method call, string-keyed table lookups, the end-state and shift checks — was
about a third of the parse time.  :class:`Driver` runs the same automaton: it takes the parse
table Lark built from ``grammars/hddl.lark`` (states, shifts, reductions, gotos) and the same
rule callbacks (the transformer of :mod:`hddl.parsing.transform`, as :func:`core._tune` left
them), re-keyed by small integers, and walks it in one function with everything in locals.  It
adapts keyword tokens to the parser state exactly as :class:`~hddl.parsing.lexer.TokenLexer`
does (same state, same rule).  So on input that parses it performs the same shifts and the same
reductions in the same order, calling the same callbacks with the same children: the result is
the same object graph.

It does not report errors.  On the first token the table has no action for, it raises
:class:`NoParse`; the caller then parses the block again with Lark's own driver, which raises the
``UnexpectedToken`` (parser state, interactive parser for ``accepts()``, ``match_examples``) the
error messages are made from — so every diagnostic is exactly what it was.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

from lark.parsers.lalr_analysis import Shift

from .lexer import Block, Tok
from .limits import EVERY, budget

if TYPE_CHECKING:  # pragma: no cover
    from lark import Lark

__all__ = ["Driver", "NoParse", "driver_for"]


class NoParse(Exception):
    """The block does not parse (the caller asks Lark's driver why): ``args`` are the index of
    the token without an action and the state stack there."""


#: token types whose type never depends on the parser state (see lexer._FIXED)
_FIXED = ("LPAR", "RPAR", "VAR", "NAME")


class Driver:
    """Lark's LALR table for one :class:`~lark.Lark` instance, indexed by integers."""

    def __init__(self, lark: Lark) -> None:
        parser = lark.parser.parser.parser
        table = parser.parse_table
        callbacks = parser.callbacks
        self.lexer = lark.parser.lexer
        self.states: dict[Any, dict[str, Any]] = table.states
        symbols: dict[str, int] = {}
        for acts in table.states.values():
            for sym in acts:
                symbols.setdefault(str(sym), len(symbols))
        self.ids = symbols
        self.names = {i: s for s, i in symbols.items()}
        rule_ids: dict[int, int] = {}
        rules: list[tuple[int, Any, int]] = []
        n_states = max(table.states) + 1
        act: list[dict[int, int]] = [{} for _ in range(n_states)]
        for state, acts in table.states.items():
            row = act[state]
            for sym, (action, arg) in acts.items():
                if action is Shift:
                    row[symbols[str(sym)]] = arg
                    continue
                r = rule_ids.get(id(arg))
                if r is None:
                    r = rule_ids[id(arg)] = len(rules)
                    origin = str(arg.origin.name)
                    if origin not in symbols:  # pragma: no cover - a rule with no goto
                        symbols[origin] = len(symbols)
                    size = len(arg.expansion)
                    rules.append((size, _compiled(callbacks[arg], size), symbols[origin]))
                row[symbols[str(sym)]] = -1 - r
        self.act = act
        self.rules = rules
        # per rule: its callback name (alias or rule name) and whether it is a helper rule of
        # an inlined list (`(VAR | NAME)*` becomes `__atom_star_0`), for the flat shortcut
        self.rule_names: list[str] = [""] * len(rules)
        self.helper: list[bool] = [False] * len(rules)
        for state_acts in table.states.values():
            for _sym, (action, arg) in state_acts.items():
                if action is Shift:
                    continue
                idx = rule_ids[id(arg)]
                origin = str(arg.origin.name)
                self.rule_names[idx] = str(arg.alias or origin)
                self.helper[idx] = origin.startswith("__") and ("_star" in origin or "_plus" in origin)
        self.lpar_id = symbols["LPAR"]
        self.name_id = symbols.get("NAME", -1)
        self.var_id = symbols.get("VAR", -1)
        builder = getattr(lark.options, "transformer", None)
        self.flat_builders: dict[str, Any] = {}
        for kind in ("atom", "fluent", "subtask_plain"):
            fn = getattr(builder, f"flat_{kind}", None)
            if fn is not None:
                self.flat_builders[kind] = fn
        self.flat_rules: dict[tuple[int, tuple[int, ...]], Any] = {}
        self.start_states: dict[str, int] = dict(table.start_states)
        self.end_states: dict[str, int] = dict(table.end_states)
        self.fixed = frozenset(symbols[t] for t in _FIXED if t in symbols)
        self.end_id = symbols.get("$END", -1)
        self.rpar_id = symbols["RPAR"]
        #: word -> symbol id of its base type (names repeat a lot)
        self.word_ids: dict[str, int] = {}

    def _flat(self, state: int, k: int, hi: int, vals: list[str], starts: list[int]) -> Any:
        """``(NAME arg ...)`` at token ``k`` (``arg``: names and variables only) reduced in one
        step, or None: the value the grammar's rule gives it, the state after its goto, the
        index of its ')'.

        Atoms, fluents and plain subtasks are most of a domain's tokens; the table would shift
        each token and reduce the argument list step by step.  Whether a state may take the
        shortcut is decided once per (state, argument types) by running the table on the token
        types (:meth:`_flat_rule`): exactly one rule — ``atom``, ``fluent`` or
        ``subtask_plain`` — must cover the tokens, reached through the argument list's own
        helper rules only, and the state after ')' must reduce it whatever comes next.  The
        node is then built by the same transformer code, from the token list directly.
        """
        m = k + 1
        if m >= hi:
            return None
        word_get = self.word_ids.get
        name_id = self.name_id
        if word_get(vals[m]) != name_id:
            return None
        var_id = self.var_id
        types: list[int] = []
        m += 1
        while m < hi:
            w = word_get(vals[m])
            if w in (var_id, name_id):
                types.append(w)
                m += 1
            else:
                break
        if m >= hi or vals[m] != ")" or len(types) > 12:
            return None
        key = (state, tuple(types))
        got = self.flat_rules.get(key)
        if got is None:
            got = self.flat_rules[key] = self._flat_rule(state, types)
        if got is False:
            return None
        build, goto = got
        return build(vals, starts, k, m, [t == var_id for t in types]), goto, m

    def _flat_rule(self, state: int, types: list[int]) -> Any:
        """(builder, goto state) when ``(NAME types...)`` from ``state`` is one reduction of a
        rule with a flat builder (see :meth:`_flat`), else False."""
        act, rules = self.act, self.rules
        stack = [state]
        for t in [self.lpar_id, self.name_id, *types, self.rpar_id]:
            while True:
                code = act[stack[-1]].get(t)
                if code is None:
                    return False
                if code >= 0:
                    stack.append(code)
                    break
                size, _cb, nt = rules[~code]
                if not self.helper[~code] or len(stack) - size < 3:
                    return False  # a reduction other than the argument list's own
                if size:
                    del stack[-size:]
                stack.append(act[stack[-1]][nt])
        codes = set(act[stack[-1]].values())
        if len(codes) != 1:
            return False
        code = codes.pop()
        if code >= 0:
            return False
        r = ~code
        size, _cb, nt = rules[r]
        build = self.flat_builders.get(self.rule_names[r])
        if build is None or len(stack) - size != 1:
            return False
        goto = act[state].get(nt)
        if goto is None or goto < 0:
            return False
        return build, goto

    def expected(self, stack: list[int]) -> set[str]:
        """The terminals that can be shifted with the state stack ``stack`` (without the end):
        each is run through the reductions it triggers, as Lark's ``accepts()`` does, since a
        merged LALR state lists more than its context allows."""
        act, rules, names = self.act, self.rules, self.names
        out: set[str] = set()
        for t in act[stack[-1]]:
            name = names[t]
            if not name.isupper() or name == "$END":
                continue
            st = list(stack)
            for _ in range(10_000):
                code = act[st[-1]].get(t)
                if code is None:
                    break
                if code >= 0:
                    out.add(name)
                    break
                size, _cb, nt = rules[~code]
                if size:
                    del st[-size:]
                st.append(act[st[-1]][nt])
        return out

    def _word_id(self, v: str) -> int:
        i = self.word_ids.get(v)
        if i is None:
            t = self.lexer.base_type(v)
            i = self.ids.get(t, -1)
            if i < 0:  # a terminal no state shifts: an id of its own, for the lexer's rule
                i = self.ids[t] = len(self.ids)
                self.names[i] = t
            if len(self.word_ids) < 200_000:
                self.word_ids[v] = i
        return i

    def parse(self, block: Block, start: str) -> Any:
        """The value of ``start`` over ``block`` (tokens, synthetic ')'s, end of input);
        :class:`NoParse` where the table has no action."""
        toks = block.tokens
        lo, hi = block.lo, block.hi
        vals = toks.values
        starts = toks.starts
        act = self.act
        rules = self.rules
        names = self.names
        fixed = self.fixed
        word_get = self.word_ids.get
        word_id = self._word_id
        end_state = self.end_states[start]
        state = self.start_states[start]
        sstack = [state]
        vstack: list[Any] = []
        push_s = sstack.append
        push_v = vstack.append
        lpar = self.lpar_id
        flat = self._flat
        k = lo - 1
        last = hi - 1
        # with limits in force the tokens are read in slabs of EVERY, each reported (see
        # hddl.parsing.limits); without, in one slab: no per-token cost either way
        limits = budget()
        slab = last if limits is None else min(last, k + EVERY)
        while True:
            mark = k
            while k < slab:
                k += 1
                v = vals[k]
                tid = word_get(v)
                if tid is None:
                    tid = word_id(v)
                row = act[state]
                if tid not in fixed and tid not in row:
                    # the lexer's rule: adapt where the base type is not accepted in this state
                    block.index = k
                    name = self.lexer.adapt(names.get(tid, ""), v, k, self.states[state], block)
                    tid = self.ids.get(name, -1)
                    tok = Tok(name, v, starts[k], starts[k] + len(v))
                else:
                    tok = Tok(names[tid], v, starts[k], starts[k] + len(v))
                while True:
                    code = row.get(tid)
                    if code is None:
                        raise NoParse(k, sstack)
                    if code >= 0:
                        if tid == lpar:
                            got = flat(state, k, hi, vals, starts)
                            if got is not None:
                                # a whole flat `(name args ...)` read at once (see _flat)
                                value, state, k = got
                                push_s(state)
                                push_v(value)
                                break
                        push_s(code)
                        push_v(tok)
                        state = code
                        break
                    size, cb, nt = rules[~code]
                    if cb is None:  # a one-child rule that passes its child up (`?rule`, `!x`)
                        del sstack[-1]
                        state = act[sstack[-1]][nt]
                        push_s(state)
                        row = act[state]
                        continue
                    if size:
                        children = vstack[-size:]
                        del vstack[-size:]
                        del sstack[-size:]
                    else:
                        children = []
                    value = cb(children)
                    state = act[sstack[-1]][nt]
                    push_s(state)
                    push_v(value)
                    row = act[state]
            if limits is None:
                break
            limits.work(k - mark)
            if k >= last:
                break
            slab = min(last, k + EVERY)
        block.index = hi
        at = block.close_at
        rpar = self.rpar_id
        for _ in range(block.close):
            tok = Tok("RPAR", ")", at, at)
            row = act[state]
            while True:
                code = row.get(rpar)
                if code is None:
                    raise NoParse(hi, sstack)
                if code >= 0:
                    push_s(code)
                    push_v(tok)
                    state = code
                    break
                size, cb, nt = rules[~code]
                if cb is None:  # a one-child rule that passes its child up (`?rule`, `!x`)
                    del sstack[-1]
                    state = act[sstack[-1]][nt]
                    push_s(state)
                    row = act[state]
                    continue
                if size:
                    children = vstack[-size:]
                    del vstack[-size:]
                    del sstack[-size:]
                else:
                    children = []
                value = cb(children)
                state = act[sstack[-1]][nt]
                push_s(state)
                push_v(value)
                row = act[state]
        end = self.end_id
        while True:
            code = act[state].get(end)
            if code is None or code >= 0:
                raise NoParse(hi, sstack)
            size, cb, nt = rules[~code]
            if cb is None:
                del sstack[-1]
                state = act[sstack[-1]][nt]
                push_s(state)
                if state == end_state:
                    return vstack[-1]
                continue
            if size:
                children = vstack[-size:]
                del vstack[-size:]
                del sstack[-size:]
            else:
                children = []
            value = cb(children)
            state = act[sstack[-1]][nt]
            push_s(state)
            push_v(value)
            if state == end_state:
                return vstack[-1]


def _compiled(cb: Any, size: int) -> Any:
    """The rule callback ``cb`` as the loop calls it: ``None`` for a one-child rule whose
    callback returns its child (Lark's ``ExpandSingleChild`` of a ``?rule``, the tuned
    ``_same``, the transformer's ``_first``); a Lark child filter unrolled into one list display
    (what ``ChildFilterLALR_NoPlaceholders.__call__`` computes, without its loop); else ``cb``."""
    kind = type(cb).__name__
    if size == 1 and (kind == "ExpandSingleChild" or getattr(cb, "__name__", "") in ("_same", "_first")):
        return None
    if kind == "ChildFilterLALR_NoPlaceholders":
        inc = getattr(cb, "to_include", None)
        if isinstance(inc, list) and all(isinstance(x, tuple) and len(x) == 2 for x in inc):
            parts = ", ".join(f"*c[{i}].children" if expand else f"c[{i}]" for i, expand in inc)
            scope: dict[str, Any] = {"nb": cb.node_builder}
            exec(f"def f(c):\n    return nb([{parts}])\n", scope)
            return scope["f"]
    return cb


#: the driver of each Lark parser (weakly keyed: a parser that is dropped takes its driver along)
_DRIVERS: weakref.WeakKeyDictionary[Any, tuple[Any, Driver]] = weakref.WeakKeyDictionary()


def driver_for(lark: Lark) -> Driver:
    """The driver of ``lark`` (made on first use, after :func:`core._tune` ran; a change of
    the callbacks — tuning after first use — makes a new one)."""
    callbacks = lark.parser.parser.parser.callbacks
    got = _DRIVERS.get(lark)
    if got is not None and got[0] is callbacks:
        return got[1]
    d = Driver(lark)
    _DRIVERS[lark] = (callbacks, d)
    return d
