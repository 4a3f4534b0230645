"""A tight LALR loop over Lark's own parse table, for input that parses.

Lark's driver (``ParserState.feed_token``) is the parser of record; its per-token cost — a
generator step, a method call, string-keyed table lookups, the end-state and shift checks — was
about a third of the parse time.  :class:`Driver` runs the same automaton: the parse table Lark
built from ``grammars/hddl.lark`` (states, shifts, reductions, gotos) re-keyed by small integers
(:class:`hddl.parsing.tables.Tables`, plain data that is cached, so this module needs no Lark)
and the same rule callbacks (the transformer of :mod:`hddl.parsing.transform`, wrapped as Lark
and :func:`hddl.parsing.lark_build.tune` wrap them), and walks it in one function with
everything in locals.  It adapts keyword tokens to the parser state exactly as
:class:`~hddl.parsing.lexer.TokenLexer` does (same state, same rule).  So on input that parses it performs the same shifts and the same
reductions in the same order, calling the same callbacks with the same children: the result is
the same object graph.

It does not report errors.  On the first token the table has no action for, it raises
:class:`NoParse`; the caller then parses the block again with Lark's own driver, which raises the
``UnexpectedToken`` (parser state, interactive parser for ``accepts()``, ``match_examples``) the
error messages are made from — so every diagnostic is exactly what it was.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .lexer import Block, Tok
from .limits import EVERY, budget

if TYPE_CHECKING:  # pragma: no cover
    from .lexer import BlockLexer
    from .tables import Tables

__all__ = ["Driver", "NoParse"]


class NoParse(Exception):
    """The block does not parse (the caller asks Lark's driver why): ``args`` are the index of
    the token without an action and the state stack there."""


#: token types whose type never depends on the parser state (see lexer._FIXED)
_FIXED = ("LPAR", "RPAR", "VAR", "NAME")


class Driver:
    """The LALR automaton of :class:`~hddl.parsing.tables.Tables`, run over blocks of tokens."""

    def __init__(self, tables: Tables, callbacks: list[Any], lexer: BlockLexer, builder: Any) -> None:
        self.lexer = lexer
        symbols = {s: i for i, s in enumerate(tables.symbols)}
        self.ids = symbols
        self.names = dict(enumerate(tables.symbols))
        rules = [(size, cb, nt) for (size, nt, _name, _helper, _spec), cb in zip(tables.rules, callbacks, strict=True)]
        act = tables.act
        #: per state, the symbol names it has an action for (what the lexer's rule looks at)
        self.states = _StateNames(act, self.names)
        self.act = act
        self.rules = rules
        # per rule: its callback name (alias or rule name) and whether it is a helper rule of
        # an inlined list (`(VAR | NAME)*` becomes `__atom_star_0`), for the flat shortcut
        self.rule_names: list[str] = [r[2] for r in tables.rules]
        self.helper: list[bool] = [r[3] for r in tables.rules]
        self.lpar_id = symbols["LPAR"]
        self.name_id = symbols.get("NAME", -1)
        self.var_id = symbols.get("VAR", -1)
        self.flat_builders: dict[str, Any] = {}
        for kind in ("atom", "fluent", "subtask_plain"):
            fn = getattr(builder, f"flat_{kind}", None)
            if fn is not None:
                self.flat_builders[kind] = fn
        self.flat_rules: dict[tuple[int, tuple[int, ...]], Any] = {}
        self.start_states: dict[str, int] = dict(tables.start_states)
        self.end_states: dict[str, int] = dict(tables.end_states)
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


class _StateNames:
    """``states[state]``: the names of the symbols ``state`` has an action for, in the
    table's order, as a dict (made on first use: only keyword tokens the state does not take
    as they are need it)."""

    __slots__ = ("act", "made", "names")

    def __init__(self, act: list[dict[int, int]], names: dict[int, str]) -> None:
        self.act = act
        self.names = names
        self.made: dict[int, dict[str, None]] = {}

    def __getitem__(self, state: int) -> dict[str, None]:
        got = self.made.get(state)
        if got is None:
            names = self.names
            got = self.made[state] = dict.fromkeys(names[t] for t in self.act[state])
        return got
