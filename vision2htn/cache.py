"""The on-disk reply cache (SQLite, WAL): a completed model reply is never paid for twice.

The key is the sha256 of the canonical request: provider, model, wire version and the abstract
request with every image replaced by its sha256 (see ``ModelRequest.canonical``).  Neither keys
nor headers are part of it, and neither is stored: a row holds the key, the provider and model,
the canonical request (text and image hashes) and the parsed reply.

Modes: ``read-write`` (look up, call on a miss, store), ``replay`` (look up only; a miss is an
error and nothing is sent) and ``off``.  Each write is one SQLite transaction, so a row is
either fully there or absent; WAL mode and a busy timeout make it safe for several processes
(parallel experiment workers) to share one file.

>>> import tempfile, pathlib
>>> c = ReplyCache(pathlib.Path(tempfile.mkdtemp()) / "replies.sqlite")
>>> c.get("0" * 64) is None
True
"""

from __future__ import annotations

import enum
import hashlib
import json
import os
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

from .providers.base import ProviderReply

__all__ = ["CacheError", "CacheMode", "ReplyCache", "default_cache_path", "request_key"]


class CacheError(OSError):
    """The cache file cannot be opened or written (the message names the file)."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS replies (
    key TEXT PRIMARY KEY,
    provider TEXT NOT NULL,
    model TEXT NOT NULL,
    created REAL NOT NULL,
    request TEXT NOT NULL,
    reply TEXT NOT NULL
)
"""


class CacheMode(str, enum.Enum):
    READ_WRITE = "read-write"
    REPLAY = "replay"
    OFF = "off"

    @classmethod
    def parse(cls, value: str | CacheMode) -> CacheMode:
        if isinstance(value, CacheMode):
            return value
        v = value.strip().lower().replace("_", "-")
        aliases = {"rw": "read-write", "replay-only": "replay", "readonly": "replay", "none": "off"}
        v = aliases.get(v, v)
        try:
            return cls(v)
        except ValueError:
            raise ValueError(
                f"unknown cache mode {value!r}: expected read-write, replay or off"
            ) from None


def canonical_json(obj: Any) -> str:
    """Deterministic JSON: sorted keys, no whitespace, UTF-8 kept."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def request_key(canonical_request: dict[str, Any]) -> str:
    """The sha256 (hex) of a canonical request.

    >>> request_key({"a": 1}) == request_key({"a": 1})
    True
    """
    return hashlib.sha256(canonical_json(canonical_request).encode("utf-8")).hexdigest()


def default_cache_path() -> Path:
    """``$VISION2HTN_CACHE`` or ``$XDG_CACHE_HOME/vision2htn/replies.sqlite`` (``~/.cache``)."""
    explicit = os.environ.get("VISION2HTN_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vision2htn" / "replies.sqlite"


class ReplyCache:
    """A reply cache in one SQLite file (created on first use, with its folder)."""

    def __init__(self, path: str | os.PathLike[str], *, timeout: float = 30.0) -> None:
        self.path = Path(path)
        self._timeout = timeout
        self._lock = threading.Lock()
        self._conn: sqlite3.Connection | None = None
        self._pid = -1

    def _connect(self) -> sqlite3.Connection:
        # a connection must not cross a fork; reopen in a child process
        if self._conn is None or self._pid != os.getpid():
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                conn = sqlite3.connect(
                    str(self.path), timeout=self._timeout, isolation_level=None, check_same_thread=False
                )
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute("PRAGMA synchronous=NORMAL")
                conn.execute(_SCHEMA)
            except (OSError, sqlite3.Error) as exc:
                raise CacheError(f"cannot open the reply cache {self.path}: {exc}") from exc
            self._conn, self._pid = conn, os.getpid()
        return self._conn

    def check(self) -> None:
        """Open the file now (creating it): a :class:`CacheError` if that is impossible."""
        with self._lock:
            self._connect()

    def get(self, key: str) -> ProviderReply | None:
        """The stored reply for ``key``, or ``None``."""
        with self._lock:
            try:
                row = self._connect().execute(
                    "SELECT reply FROM replies WHERE key = ?", (key,)
                ).fetchone()
            except sqlite3.Error as exc:
                raise CacheError(f"cannot read the reply cache {self.path}: {exc}") from exc
        if row is None:
            return None
        try:
            return ProviderReply.model_validate_json(row[0])
        except ValueError:
            return None  # a row written by an incompatible version is a miss

    def put(
        self, key: str, reply: ProviderReply, *, provider: str, model: str, request: dict[str, Any]
    ) -> None:
        """Store a reply (one transaction: the row is written whole or not at all)."""
        payload = (
            key,
            provider,
            model,
            time.time(),
            canonical_json(request),
            reply.model_dump_json(),
        )
        with self._lock:
            conn = self._connect()
            try:
                conn.execute("BEGIN IMMEDIATE")
                try:
                    conn.execute("INSERT OR REPLACE INTO replies VALUES (?, ?, ?, ?, ?, ?)", payload)
                    conn.execute("COMMIT")
                except BaseException:
                    conn.execute("ROLLBACK")
                    raise
            except sqlite3.Error as exc:
                raise CacheError(f"cannot write the reply cache {self.path}: {exc}") from exc

    def __contains__(self, key: str) -> bool:
        with self._lock:
            row = self._connect().execute("SELECT 1 FROM replies WHERE key = ?", (key,)).fetchone()
        return row is not None

    def __len__(self) -> int:
        with self._lock:
            (n,) = self._connect().execute("SELECT COUNT(*) FROM replies").fetchone()
        return int(n)

    def close(self) -> None:
        with self._lock:
            if self._conn is not None and self._pid == os.getpid():
                self._conn.close()
            self._conn = None

    def __enter__(self) -> ReplyCache:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
