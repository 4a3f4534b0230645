"""The per-user cache directory of hddl's start-up caches: the parser's tables and Lark's built
parser (:mod:`hddl.parsing.cache`) and the generated methods of the AST classes
(:mod:`hddl.frozen`).

Where: ``$XDG_CACHE_HOME/hddl`` when ``XDG_CACHE_HOME`` is an absolute path (the XDG spec ignores
a relative one), else ``~/.cache/hddl``; ``HDDL_NO_PARSER_CACHE=1`` turns every one of them off.
Each file is written atomically and checked when read: what cannot be read or written is simply
made again, nothing is printed.

Old files are removed: every version of the package, the grammar or Python writes files of its
own, so without a rule the directory would only grow.  A file that is read is marked used (its
modification time set to now, at most once a week, so a start-up costs one ``stat`` per file);
when a file is written, the files of the same kind (``tables-``, ``lark-``, ``frozen-``) not used
for :data:`STALE_DAYS` days are removed, and so are temporary files a killed process left.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

__all__ = ["STALE_DAYS", "atomic_write_bytes", "cache_dir", "mark_used", "prune"]

#: a cache file not read or written for this many days is removed when another of its kind is
#: written
STALE_DAYS = 30
#: a file read is marked used only when its mark is older than this (seconds): one ``utime``
#: a week, not one per start-up
_REFRESH = 7 * 86400
#: a temporary file of an interrupted write older than this (seconds) is removed
_TMP_AGE = 86400
_DAY = 86400.0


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
    with contextlib.suppress(OSError):
        prune(path)


def mark_used(path: Path, *, now: float | None = None) -> None:
    """Mark the cache file ``path`` as used (its modification time set to now) when its mark is
    more than a week old, so :func:`prune` keeps it; a file that cannot be touched (read-only
    cache) is left as it is."""
    now = time.time() if now is None else now
    with contextlib.suppress(OSError):
        if now - os.stat(path).st_mtime > _REFRESH:
            os.utime(path, (now, now))


def prune(written: Path, *, now: float | None = None, days: float = STALE_DAYS) -> list[Path]:
    """Remove the files of ``written``'s kind (the same name up to its first ``-``) in its
    directory that were not used for ``days`` days, and temporary files older than a day; the
    files removed.  ``written`` itself, other kinds and files that are not the cache's are never
    touched.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> old, new = d / "tables-0001.marshal", d / "tables-0002.marshal"
    >>> _ = old.write_bytes(b"x"), new.write_bytes(b"y")
    >>> os.utime(old, (0, 0))
    >>> [p.name for p in prune(new)]
    ['tables-0001.marshal']
    """
    now = time.time() if now is None else now
    kind = written.name.split("-", 1)[0] + "-"
    if kind == "-" or kind == ".tmp-":
        return []
    removed: list[Path] = []
    for entry in os.scandir(written.parent):
        name = entry.name
        if name == written.name:
            continue
        if name.startswith(kind):
            limit = days * _DAY
        elif name.startswith(".tmp-"):
            limit = _TMP_AGE
        else:
            continue
        try:
            if not entry.is_file(follow_symlinks=False) or now - entry.stat().st_mtime <= limit:
                continue
            os.unlink(entry.path)
        except OSError:  # gone already (another process pruned it) or not ours to remove
            continue
        removed.append(Path(entry.path))
    return removed
