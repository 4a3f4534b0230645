"""The per-user cache directory of hddl's start-up caches: the parser's tables and Lark's built
parser (:mod:`hddl.parsing.cache`) and the generated methods of the AST classes
(:mod:`hddl.frozen`).

Where: ``$XDG_CACHE_HOME/hddl`` when ``XDG_CACHE_HOME`` is an absolute path (the XDG spec ignores
a relative one), else ``~/.cache/hddl``; ``HDDL_NO_PARSER_CACHE=1`` turns every one of them off.
Each file is written atomically and checked when read: what cannot be read or written is simply
made again, nothing is printed.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["atomic_write_bytes", "cache_dir"]


def cache_dir() -> Path | None:
    """The per-user cache directory (``None`` when caching is off or no home is known)."""
    if os.environ.get("HDDL_NO_PARSER_CACHE", "").strip() not in ("", "0"):
        return None
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "hddl"
    try:
        return Path.home() / ".cache" / "hddl"
    except (RuntimeError, KeyError, OSError):  # no home directory (some containers)
        return None


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """``data`` in ``path`` all or nothing: a temporary file beside it, then ``os.replace``
    (the directory is made private, 0o700, when it does not exist); ``OSError`` on failure,
    with no temporary file left."""
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
