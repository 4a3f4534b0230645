"""The per-user start-up cache keeps what is used and removes what no version uses any more."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hddl.usercache import STALE_DAYS, atomic_write_bytes, mark_used, prune

DAY = 86400.0


def _file(d: Path, name: str, age_days: float, now: float) -> Path:
    p = d / name
    p.write_bytes(b"data")
    os.utime(p, (now - age_days * DAY, now - age_days * DAY))
    return p


def test_writing_a_file_removes_stale_files_of_its_kind_only(tmp_path: Path) -> None:
    now = time.time()
    stale = _file(tmp_path, "tables-00000001.marshal", STALE_DAYS + 1, now)
    fresh = _file(tmp_path, "tables-00000002.marshal", STALE_DAYS - 1, now)
    other_kind = _file(tmp_path, "frozen-00000003.marshal", STALE_DAYS + 100, now)
    not_ours = _file(tmp_path, "notes.txt", 1000, now)
    old_tmp = _file(tmp_path, ".tmp-abc.marshal", 2, now)
    new_tmp = _file(tmp_path, ".tmp-def.marshal", 0.1, now)
    atomic_write_bytes(tmp_path / "tables-00000009.marshal", b"new")
    left = {p.name for p in tmp_path.iterdir()}
    assert stale.name not in left and old_tmp.name not in left
    assert {fresh.name, other_kind.name, not_ours.name, new_tmp.name, "tables-00000009.marshal"} <= left


def test_prune_never_removes_the_file_written_nor_directories(tmp_path: Path) -> None:
    now = time.time()
    written = _file(tmp_path, "lark-aa.pickle", 400, now)
    (tmp_path / "lark-dir").mkdir()
    os.utime(tmp_path / "lark-dir", (0, 0))
    assert prune(written, now=now) == []
    assert written.exists() and (tmp_path / "lark-dir").is_dir()


def test_a_file_read_is_marked_used_once_a_week(tmp_path: Path) -> None:
    now = time.time()
    old = _file(tmp_path, "frozen-01.marshal", STALE_DAYS + 5, now)
    recent = _file(tmp_path, "frozen-02.marshal", 3, now)
    before = recent.stat().st_mtime
    mark_used(old, now=now)
    mark_used(recent, now=now)
    assert abs(old.stat().st_mtime - now) < 2
    assert recent.stat().st_mtime == before  # no write on every start-up
    assert prune(tmp_path / "frozen-03.marshal", now=now) == []  # both count as used now


def test_marking_a_missing_file_is_harmless_and_a_missing_directory_is_reported(tmp_path: Path) -> None:
    mark_used(tmp_path / "absent.marshal")
    assert not (tmp_path / "absent.marshal").exists()
    with pytest.raises(OSError):  # atomic_write_bytes suppresses this; a direct caller sees it
        prune(tmp_path / "absent" / "tables-1.marshal", now=time.time())


def test_a_cache_that_cannot_be_written_still_parses(tmp_path: Path) -> None:
    (tmp_path / "hddl").write_text("a file where the cache directory should be")  # even root cannot mkdir
    out = subprocess.run([sys.executable, "-c", "import hddl; print(hddl.parse_domain('(define (domain d))').name)"],
                         env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)}, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "d" and out.stderr == "", out.stderr


def test_the_parser_and_the_ast_mark_their_cache_files_used(tmp_path: Path) -> None:
    """A cold start writes the caches, a warm one reads them and marks them used: files made to
    look 40 days old are young again after one more start, so an old installed version that is
    still run keeps its files."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("HDDL_NO_PARSER_CACHE", None)
    code = "import hddl; hddl.parse_domain('(define (domain d) (:action a :parameters ()))')"
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    files = sorted((tmp_path / "hddl").iterdir())
    kinds = {p.name.split("-", 1)[0] for p in files}
    assert {"tables", "frozen"} <= kinds, kinds
    old = time.time() - 40 * DAY
    for p in files:
        os.utime(p, (old, old))
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    after = sorted((tmp_path / "hddl").iterdir())
    assert [p.name for p in after] == [p.name for p in files]  # nothing rebuilt, nothing lost
    for p in after:
        if p.name.startswith(("tables-", "frozen-")):
            assert time.time() - p.stat().st_mtime < DAY, p.name
