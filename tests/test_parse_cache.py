"""The built parser is cached per user (issue 18 §1): read back instead of rebuilt, keyed by the
grammar, written atomically, and every kind of trouble with the cache falls back to building."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

import hddl
from hddl.parsing import cache, core, lark_build

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = sorted((ROOT / "examples").rglob("*.hddl"))[:6]
OPTIONS = {"parser": "lalr", "start": core.START_RULES, "maybe_placeholders": False}


@pytest.fixture
def xdg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE", raising=False)
    return tmp_path / "xdg" / "hddl"


def _results(parser: tuple[Any, Any], monkeypatch: pytest.MonkeyPatch) -> list[object]:
    monkeypatch.setattr(core, "_PARSER", core.Parser.from_lark(*parser))
    out: list[object] = []
    for path in SAMPLES:
        text = path.read_text(encoding="utf-8")
        for t in (text, text.replace(":parameters", ":parameters )", 1)):
            r = hddl.load(t, filename=str(path))
            out.append((r.node, [(d.code, d.message, d.span, d.hint) for d in r.report]))
    return out


def _cache_files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir()) if d.is_dir() else []


def test_built_then_read_back_with_the_same_results(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = core.build_parser()
    assert core.PARSER_ORIGIN == "built"
    [name] = _cache_files(xdg)
    assert name.startswith("lark-") and name.endswith(".pickle")
    second = core.build_parser()
    assert core.PARSER_ORIGIN == "cache"
    # the guarded tuning works on a parser read from the cache as on a built one
    assert lark_build.tuning_problems(core.build_parser(tune=False)[0]) == []
    assert SAMPLES
    assert _results(second, monkeypatch) == _results(first, monkeypatch)
    assert _results(second, monkeypatch) == _results(core.build_parser(cache=False), monkeypatch)


def test_key_follows_the_grammar_and_lark() -> None:
    g = core.grammar_text()
    a = cache.cache_file(g, OPTIONS)
    assert a is not None
    assert cache.cache_file(g + "\n// edited\n", OPTIONS) != a
    assert cache.cache_file(g, {**OPTIONS, "maybe_placeholders": True}) != a
    assert cache.cache_file(g, OPTIONS) == a


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"garbage\x00\xff" * 100,
        cache._MAGIC + b"0" * 64 + b"\n" + b"\x80\x05not a pickle",  # another grammar's key
    ],
    ids=["empty", "garbage", "other-key"],
)
def test_corrupt_cache_file_is_rebuilt_and_replaced(xdg: Path, content: bytes) -> None:
    core.build_parser()
    [name] = _cache_files(xdg)
    (xdg / name).write_bytes(content)
    lark, _ = core.build_parser()
    assert core.PARSER_ORIGIN == "built"
    assert lark.parse is not None
    assert _cache_files(xdg) == [name]  # replaced in place, no temporary file left
    core.build_parser()
    assert core.PARSER_ORIGIN == "cache"


def test_truncated_cache_file_is_rebuilt(xdg: Path) -> None:
    core.build_parser()
    [name] = _cache_files(xdg)
    data = (xdg / name).read_bytes()
    (xdg / name).write_bytes(data[: len(data) // 2])
    core.build_parser()
    assert core.PARSER_ORIGIN == "built"
    assert len((xdg / name).read_bytes()) > len(data) // 2  # a whole file again
    core.build_parser()
    assert core.PARSER_ORIGIN == "cache"


def test_unwritable_cache_dir_falls_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # XDG_CACHE_HOME names a file: the directory can never be made (deterministic, even as root)
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE", raising=False)
    parser = core.build_parser()
    assert core.PARSER_ORIGIN == "built-unstored"
    monkeypatch.setattr(core, "_PARSER", core.Parser.from_lark(*parser))
    assert hddl.parse_domain("(define (domain d) (:action a))").actions[0].name == "a"


def test_read_only_cache_dir_falls_back(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a read-only directory, simulated where the write happens (permission bits do not stop root)
    xdg.mkdir(parents=True)

    def refuse(*args: object, **kwargs: object) -> tuple[int, str]:
        raise PermissionError(13, "Permission denied", str(xdg))

    monkeypatch.setattr("tempfile.mkstemp", refuse)
    core.build_parser()
    assert core.PARSER_ORIGIN == "built-unstored"
    assert _cache_files(xdg) == []


def test_failed_write_leaves_no_temporary_file(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.replace", full)
    core.build_parser()
    assert core.PARSER_ORIGIN == "built-unstored"
    assert _cache_files(xdg) == []


def test_cache_can_be_turned_off(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HDDL_NO_PARSER_CACHE", "1")
    core.build_parser()
    assert core.PARSER_ORIGIN == "built-nocache"
    assert not xdg.exists()


def test_relative_xdg_is_ignored(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # the XDG spec: a relative path is invalid and must be ignored
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE", raising=False)
    assert cache.cache_dir() == tmp_path / ".cache" / "hddl"


def test_cache_dir_is_private(xdg: Path) -> None:
    core.build_parser()
    assert xdg.is_dir()
    if os.name == "posix":
        assert (xdg.stat().st_mode & 0o077) == 0
