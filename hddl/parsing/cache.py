"""The built LALR parser, kept between processes.

Building the Lark parser from ``grammars/hddl.lark`` (LALR analysis of the whole grammar) takes
about 0.1–0.16 s, which every ``hddl`` command used to pay.  The built parser is stored with
Lark's own serialization (``Lark.save``, what Lark's ``cache=`` option writes) in a per-user
cache directory and read back in a few milliseconds.  The grammar file stays the single
source: a cache file is keyed by the SHA-256 of the grammar text, the Lark version, the Python
version and the options, so editing the grammar or upgrading Lark simply builds (and stores) a
new one.

Where: ``$XDG_CACHE_HOME/hddl`` when ``XDG_CACHE_HOME`` is an absolute path, else
``~/.cache/hddl``; ``HDDL_NO_PARSER_CACHE=1`` turns the cache off.  Files are written
atomically (a temporary file in the same directory, then ``os.replace``), so a reader never
sees half a file.  Whatever goes wrong — no home directory, a read-only or full disk, a corrupt
or truncated file, a Lark that cannot read it — the parser is built as without a cache, and a
corrupt file is replaced when the directory is writable.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["cache_dir", "cache_file", "cached_lark"]

#: bumped when what is stored changes shape
FORMAT = "hddl-parser-cache-1"
_MAGIC = b"hddl-lark-cache\n"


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


def _key(grammar: str, options: dict[str, Any]) -> str:
    import lark

    shown = ",".join(f"{k}={_describe(v)}" for k, v in sorted(options.items()))
    text = "\0".join(
        [FORMAT, grammar, lark.__version__, "{}.{}".format(*sys.version_info[:2]), shown]
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _describe(v: Any) -> str:
    if isinstance(v, type):
        return f"{v.__module__}.{v.__qualname__}"
    return repr(v)


def cache_file(grammar: str, options: dict[str, Any]) -> Path | None:
    """Where the parser built from ``grammar`` with ``options`` is cached (``None``: nowhere)."""
    d = cache_dir()
    if d is None:
        return None
    return d / f"lark-{_key(grammar, options)[:40]}.pickle"


def _read(path: Path, key: bytes, transformer: Any) -> Any:
    from lark import Lark

    data = path.read_bytes()
    head = _MAGIC + key + b"\n"
    if not data.startswith(head):
        raise ValueError("not a cache file of this grammar")
    lark = Lark.__new__(Lark)
    # what Lark(cache=...) does on a hit: the stored parser with the transformer given again
    # (a transformer holds code and state, so it is never stored)
    return lark._load(io.BytesIO(data[len(head):]), transformer=transformer)


def _write(path: Path, key: bytes, lark: Any) -> None:
    buf = io.BytesIO()
    buf.write(_MAGIC + key + b"\n")
    lark.save(buf, exclude_options=("transformer",))
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".pickle")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getvalue())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def cached_lark(
    grammar: str, options: dict[str, Any], transformer: Any, build: Callable[[], Any]
) -> tuple[Any, str]:
    """The Lark parser for ``grammar``/``options`` with ``transformer``: read from the cache, or
    made by ``build()`` (and stored).  The second value says which: ``"cache"``, ``"built"``
    (and stored), ``"built-unstored"`` (the cache could not be written) or ``"built-nocache"``.
    """
    path = cache_file(grammar, options)
    if path is None:
        return build(), "built-nocache"
    key = _key(grammar, options).encode("ascii")
    try:
        return _read(path, key, transformer), "cache"
    except Exception:  # missing, corrupt, truncated, unreadable, another Lark's format: build
        pass
    lark = build()
    try:
        _write(path, key, lark)
    except Exception:  # read-only or full disk, odd permissions: the parser works without
        return lark, "built-unstored"
    return lark, "built"
