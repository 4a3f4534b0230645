"""Process-level helpers shared by the stages."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["paused_gc"]


@contextmanager
def paused_gc() -> Iterator[None]:
    """Pause Python's cyclic garbage collector inside the block (restored afterwards).

    Parsing, grounding and search allocate millions of small objects that form no cycles;
    the collector would rescan them again and again (20-40 % of the time on big inputs, and
    pauses of a second that delay reading the clock).  Reference counting still frees them.

    >>> import gc
    >>> with paused_gc():
    ...     gc.isenabled()
    False
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
