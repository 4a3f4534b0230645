"""The SQLite reply cache: modes, keys, atomicity and sharing across processes."""

from __future__ import annotations

import multiprocessing as mp
import sqlite3
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vision2htn.cache import CacheMode, ReplyCache, canonical_json, request_key
from vision2htn.providers import ProviderReply, Usage


def _reply(text: str) -> ProviderReply:
    return ProviderReply(text=text, finish_reason="stop", usage=Usage(input_tokens=1, output_tokens=2))


def test_put_get_roundtrip(tmp_path: Path) -> None:
    c = ReplyCache(tmp_path / "sub" / "r.sqlite")
    k = request_key({"x": 1})
    assert c.get(k) is None and k not in c
    c.put(k, _reply("hello"), provider="openai", model="m", request={"x": 1})
    assert c.get(k) == _reply("hello") and k in c and len(c) == 1
    c.close()
    assert ReplyCache(tmp_path / "sub" / "r.sqlite").get(k) == _reply("hello")


def test_wal_mode(tmp_path: Path) -> None:
    c = ReplyCache(tmp_path / "r.sqlite")
    c.put("k", _reply("a"), provider="p", model="m", request={})
    (mode,) = sqlite3.connect(tmp_path / "r.sqlite").execute("PRAGMA journal_mode").fetchone()
    assert mode == "wal"


def test_modes_parse() -> None:
    assert CacheMode.parse("replay-only") is CacheMode.REPLAY
    assert CacheMode.parse("READ_WRITE") is CacheMode.READ_WRITE
    assert CacheMode.parse("off") is CacheMode.OFF
    with pytest.raises(ValueError, match="read-write, replay or off"):
        CacheMode.parse("sometimes")


@given(st.dictionaries(st.text(max_size=5), st.one_of(st.integers(), st.text(max_size=5)), max_size=5))
def test_key_ignores_dict_order(d: dict[str, object]) -> None:
    reordered = dict(reversed(list(d.items())))
    assert request_key(d) == request_key(reordered)
    assert canonical_json(d) == canonical_json(reordered)


def _writer(path: str, start: int) -> None:
    c = ReplyCache(path)
    for i in range(start, start + 25):
        c.put(f"k{i}", _reply(f"r{i}"), provider="p", model="m", request={"i": i})
        assert c.get(f"k{i}") is not None
    c.close()


def test_safe_across_processes(tmp_path: Path) -> None:
    path = str(tmp_path / "shared.sqlite")
    ReplyCache(path).put("seed", _reply("s"), provider="p", model="m", request={})
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(path, n * 100)) for n in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(600)  # a guard against a hang only (spawned children import the suite)
        assert p.exitcode == 0
    c = ReplyCache(path)
    assert len(c) == 76
    assert c.get("k224") == _reply("r224")


def test_unreadable_row_is_a_miss(tmp_path: Path) -> None:
    c = ReplyCache(tmp_path / "r.sqlite")
    c.put("k", _reply("a"), provider="p", model="m", request={})
    conn = sqlite3.connect(tmp_path / "r.sqlite")
    conn.execute("UPDATE replies SET reply = '{\"bad\": 1}'")
    conn.commit()
    assert c.get("k") is None


def test_unopenable_cache_is_a_clear_error(tmp_path: Path) -> None:
    from vision2htn.cache import CacheError

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    c = ReplyCache(blocker / "r.sqlite")
    with pytest.raises(CacheError, match="cannot open the reply cache"):
        c.check()
    garbage = tmp_path / "garbage.sqlite"
    garbage.write_bytes(b"this is not a database" * 100)
    with pytest.raises(CacheError, match=str(garbage.name)):
        ReplyCache(garbage).get("k")
