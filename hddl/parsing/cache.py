"""The built LALR parser, kept between processes: Lark's parser, and the plain tables of
:mod:`hddl.parsing.tables` that the integer driver runs on.

Building the Lark parser from ``grammars/hddl.lark`` (LALR analysis of the whole grammar) takes
about 0.1–0.16 s, which every ``hddl`` command used to pay.  The built parser is stored with
Lark's own serialization (``Lark.save``, what Lark's ``cache=`` option writes) in a per-user
cache directory and read back in a few milliseconds.  The grammar file stays the single
source: a cache file is keyed by the SHA-256 of the grammar text, the Lark version, the Python
version and the options, so editing the grammar or upgrading Lark simply builds (and stores) a
new one.

Where: :func:`hddl.usercache.cache_dir` — ``$XDG_CACHE_HOME/hddl`` when ``XDG_CACHE_HOME`` is an
absolute path, else ``~/.cache/hddl``; ``HDDL_NO_PARSER_CACHE=1`` turns the cache off.  Files are written
atomically (a temporary file in the same directory, then ``os.replace``), so a reader never
sees half a file.  Whatever goes wrong — no home directory, a read-only or full disk, a corrupt
or truncated file, a Lark that cannot read it — the parser is built as without a cache, and a
corrupt file is replaced when the directory is writable.

The plain tables (``tables-*.marshal``, :func:`read_tables`, :func:`write_tables`) are what a
process reads on every run: ``marshal`` data, a fraction of a millisecond to read, and no Lark
import.  A tables file holds its identity (:func:`hddl.parsing.tables.identity`: the grammar text
itself, the Lark, Python and format versions) and a CRC of the data; a file whose identity is not
this one or whose data does not match its CRC is not used (the tables are built again and the
file replaced).
"""

from __future__ import annotations

import marshal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..usercache import atomic_write_bytes as _atomic_write
from ..usercache import cache_dir, mark_used

__all__ = ["cache_dir", "cache_file", "cached_lark", "read_tables", "tables_file", "write_tables"]

#: bumped when what is stored changes shape
FORMAT = "hddl-parser-cache-1"
_MAGIC = b"hddl-lark-cache\n"
_TABLES_MAGIC = "hddl-tables-cache-1"


def _key(grammar: str, options: dict[str, Any]) -> str:
    import hashlib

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
    import io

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
    import io

    buf = io.BytesIO()
    buf.write(_MAGIC + key + b"\n")
    lark.save(buf, exclude_options=("transformer",))
    _atomic_write(path, buf.getvalue())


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
        lark = _read(path, key, transformer)
        mark_used(path)
        return lark, "cache"
    except Exception:  # missing, corrupt, truncated, unreadable, another Lark's format: build
        pass
    lark = build()
    try:
        _write(path, key, lark)
    except Exception:  # read-only or full disk, odd permissions: the parser works without
        return lark, "built-unstored"
    return lark, "built"


# ------------------------------------------------------------------------------ plain tables


def tables_file(identity: str) -> Path | None:
    """Where the tables of ``identity`` are cached (``None``: nowhere).  The name is a CRC of
    the identity; the file holds the identity itself, which is what is compared."""
    d = cache_dir()
    if d is None:
        return None
    import zlib

    return d / f"tables-{zlib.crc32(identity.encode('utf-8', 'surrogatepass')):08x}.marshal"


def read_tables(identity: str) -> bytes | None:
    """The tables data stored for ``identity``, or ``None`` (no file, another identity, a
    corrupt or truncated file, no cache)."""
    path = tables_file(identity)
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError:
        return None
    try:
        import zlib

        got = marshal.loads(raw)
        if not (isinstance(got, tuple) and len(got) == 4):
            return None
        magic, stored, crc, data = got
        if magic != _TABLES_MAGIC or stored != identity or not isinstance(data, bytes) \
                or zlib.crc32(data) != crc:
            return None
        mark_used(path)
        return data
    except Exception:  # marshal's EOFError, ValueError, TypeError on bytes that are not its own
        return None


def write_tables(identity: str, data: bytes) -> None:
    """Store tables ``data`` for ``identity`` (atomically); ``OSError`` when it cannot be."""
    path = tables_file(identity)
    if path is None:
        raise OSError("the parser cache is off")
    import zlib

    _atomic_write(path, marshal.dumps((_TABLES_MAGIC, identity, zlib.crc32(data), data)))
