"""Fixed colours per name, so the same object always looks the same in every video.

>>> from vision2htn.render.palette import distinct_colours
>>> distinct_colours(["b", "a"], ((0, 0, 255), (0, 255, 0)))
{'a': (0, 0, 255), 'b': (0, 255, 0)}
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Sequence

__all__ = ["BGR", "distinct_colours", "ink_for", "rgb"]

BGR = tuple[int, int, int]


def rgb(r: int, g: int, b: int) -> BGR:
    """An RGB triple in opencv's BGR order."""
    return (b, g, r)


def distinct_colours(names: Iterable[str], palette: Sequence[BGR]) -> dict[str, BGR]:
    """A colour of ``palette`` per name (keys as given), different for up to ``len(palette)``
    names.

    A one-letter name takes the colour of its letter (``a`` the first, ``b`` the second, …),
    any other name the one its CRC-32 picks; names are taken in natural order and a colour
    already taken moves on to the next free one.
    """
    from vision2htn.frames import natural_key

    ordered = sorted(set(names), key=lambda n: (natural_key(n), n))
    taken: set[int] = set()
    out: dict[str, BGR] = {}
    n = len(palette)
    for name in ordered:
        k = name.casefold()
        if len(k) == 1 and "a" <= k <= "z":
            idx = (ord(k) - ord("a")) % n
        else:
            idx = zlib.crc32(k.encode("utf-8")) % n
        if len(taken) < n:
            while idx in taken:
                idx = (idx + 1) % n
        taken.add(idx)
        out[name] = palette[idx]
    return out


def ink_for(colour: BGR) -> BGR:
    """Black or white, whichever reads better on ``colour``."""
    b, g, r = colour
    return (0, 0, 0) if 0.299 * r + 0.587 * g + 0.114 * b > 140 else (255, 255, 255)
