"""Characters that cannot be read or cannot be names: bytes that are not valid UTF-8 (H040) and
words holding control, escape or bidirectional-text characters or a '/' (H041), reported before
the file is parsed (the parser reads such words as names)."""

from __future__ import annotations

import re
from bisect import bisect_left

from .. import codes
from ..diagnostics import Diagnostic
from ..source import UNSAFE, Source, printable
from .lexer import Tokens
from .limits import EVERY, budget, search_in_slabs

__all__ = ["character_errors", "encoding_errors"]

#: undecodable byte sequences reported one by one before the rest are summed up
_MAX_ENCODING_ERRORS = 10


def encoding_errors(source: Source) -> list[Diagnostic]:
    """H040 for each byte sequence of the file that is not valid UTF-8 (or UTF-16): a Latin-1
    file must not pass with its names silently changed."""
    out: list[Diagnostic] = []
    bad = source.invalid
    for offset, raw in bad[:_MAX_ENCODING_ERRORS]:
        span = source.span(offset, offset + 1)
        shown = " ".join(f"0x{b:02X}" for b in raw[:8]) + (" ..." if len(raw) > 8 else "")
        what = (f"the byte {shown} is" if len(raw) == 1 else f"the bytes {shown} are") if raw else "a character is"
        out.append(
            codes.make(
                "H040",
                f"{what} not valid UTF-8 (line {span.line}, column {span.column}; read as U+FFFD)",
                span,
                hint="save the file as UTF-8 (files are read as UTF-8, with or without a BOM, or UTF-16 with a BOM)",
            )
        )
    if len(bad) > _MAX_ENCODING_ERRORS:
        offset = bad[_MAX_ENCODING_ERRORS][0]
        out.append(
            codes.make(
                "H040",
                f"{len(bad) - _MAX_ENCODING_ERRORS} more invalid byte sequence(s) after this point",
                source.span(offset, offset + 1),
            )
        )
    return out


_NAME_UNSAFE = re.compile(UNSAFE.pattern[:-1] + "/]")


def character_errors(source: Source, tokens: Tokens) -> list[Diagnostic]:
    """H041 for a word holding a control, escape or bidi character, or a '/' (other than the
    division operator): it cannot be a name, printed safely or passed to a planner.  The text is
    searched once; words are looked up only where such a character is."""
    text = source.text
    if not search_in_slabs(_NAME_UNSAFE, text):
        return []
    starts, values = tokens.starts, tokens.values
    out: list[Diagnostic] = []
    flagged: set[int] = set()
    limits = budget()
    for c, m in enumerate(_NAME_UNSAFE.finditer(text), 1):
        if limits is not None and not c % EVERY:
            limits.work(EVERY)
        k = bisect_left(starts, m.start() + 1) - 1
        if k < 0 or k in flagged or not (starts[k] <= m.start() < starts[k] + len(values[k])):
            continue  # in a comment or between words (snippets show it escaped)
        word = values[k]
        if word == "/":
            continue
        flagged.add(k)
        bad = m.group()
        what = "'/'" if bad == "/" else f"the character {printable(bad)}"
        out.append(
            codes.make(
                "H041",
                f"'{word}' cannot be a name: it holds {what}",
                source.span(starts[k], starts[k] + len(word)),
                hint="a name may not hold control, escape or bidirectional-text characters, nor '/'",
            )
        )
        if len(out) >= 100:
            break
    return out
