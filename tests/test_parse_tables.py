"""The plain LALR tables (hddl/parsing/tables.py, issue 18 §1): cached per user so that valid
input parses without importing Lark, with exactly the results of Lark's parser — nodes and every
diagnostic of a syntax error — and every kind of trouble with the cache file falls back to
building the tables from Lark again."""

from __future__ import annotations

import json
import marshal
import os
import subprocess
import sys
import zlib
from pathlib import Path
from typing import Any

import pytest

import hddl
from hddl.parsing import cache, core, tables
from hddl.parsing.transform import Builder

ROOT = Path(__file__).resolve().parent.parent
ERRORS = sorted((ROOT / "tests" / "fixtures" / "parse" / "errors").iterdir())
EXAMPLES = sorted((ROOT / "examples").rglob("*.hddl"))[:8]


@pytest.fixture
def xdg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE", raising=False)
    return tmp_path / "xdg" / "hddl"


def _texts() -> list[tuple[str, str]]:
    """Error fixtures as written, examples as written and with three kinds of syntax error."""
    out = [(str(p), p.read_text(encoding="utf-8", errors="replace")) for p in ERRORS]
    for p in EXAMPLES:
        text = p.read_text(encoding="utf-8")
        out += [(str(p), text), (str(p), text.replace(":parameters", ":parameters )", 1)),
                (str(p), text.replace(")", "", 3)), (str(p), text.replace("(:action", "(:acton", 1))]
    return out


def _diagnostics(texts: list[tuple[str, str]]) -> list[Any]:
    """What the process-wide parser says about each text, as JSON-able data."""
    out: list[Any] = []
    for name, text in texts:
        r = hddl.load(text, filename=name)
        out.append([[d.code, d.severity.value, d.message, None if d.span is None else
                     [d.span.line, d.span.column, d.span.end_line, d.span.end_column],
                     d.hint, d.context] for d in r.report])
    return out


def _tables_files(d: Path) -> list[Path]:
    return sorted(d.glob("tables-*.marshal")) if d.is_dir() else []


def _nodes(parser: core.Parser, monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    monkeypatch.setattr(core, "_PARSER", parser)
    out: list[Any] = []
    for name, text in _texts():
        r = hddl.load(text, filename=name)
        out.append((r.node, [(d.code, d.message, d.span, d.hint) for d in r.report]))
    return out


def test_built_then_read_back_with_the_same_results(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    built = core._load_parser()
    assert built.origin == "built"
    [path] = _tables_files(xdg)
    read = core._load_parser()
    assert read.origin == "cache"
    assert read._lark is None  # nothing of Lark made for the tables
    t1, t2 = built.tables, read.tables
    assert (t1.symbols, t1.act, t1.rules, t1.start_states, t1.end_states, t1.keywords) == \
        (t2.symbols, t2.act, t2.rules, t2.start_states, t2.end_states, t2.keywords)
    assert _nodes(read, monkeypatch) == _nodes(built, monkeypatch)
    assert _tables_files(xdg) == [path]


def test_syntax_errors_with_cached_tables_are_those_of_lark(tmp_path: Path) -> None:
    """A fresh process whose tables come from the cache: valid input is parsed without Lark, and
    each syntax error (Lark loaded for it) has exactly the diagnostics of a parser made from
    Lark directly (the grammar built now, no cache at all)."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    env.pop("HDDL_NO_PARSER_CACHE", None)
    texts = _texts()
    (tmp_path / "texts.json").write_text(json.dumps(texts), encoding="utf-8")
    code = (
        "import json, sys\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "import hddl\n"
        "from hddl.parsing import core\n"
        "from test_parse_tables import _diagnostics\n"
        "texts = json.load(open('texts.json', encoding='utf-8'))\n"
        "hddl.load('(define (domain d) (:predicates (p ?x)))')\n"
        "clean = 'lark' not in sys.modules\n"
        "out = _diagnostics(texts)\n"
        "print(json.dumps([core.parser().origin, clean, 'lark' in sys.modules, out]))\n"
    )
    runs = []
    for _ in range(2):  # the first fills the cache, the second reads it
        proc = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    (origin1, _, _, cold), (origin2, clean, lark_later, warm) = runs
    assert (origin1, origin2) == ("built", "cache")
    assert clean and lark_later  # Lark only for the errors
    direct = core.Parser.from_lark(*core.build_parser(cache=False))
    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(core, "_PARSER", direct)
        expected = _diagnostics(texts)
    finally:
        mp.undo()
    assert any(expected), "the texts have syntax errors"
    assert warm == expected
    assert cold == expected


def _payload(path: Path) -> tuple[str, str, int, bytes]:
    got = marshal.loads(path.read_bytes())
    assert isinstance(got, tuple)
    return got  # type: ignore[return-value]


def _corrupt(kind: str, path: Path) -> None:
    data = path.read_bytes()
    magic, ident, crc, payload = _payload(path)
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(b"garbage\x00\xff" * 100)
    elif kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "flipped-byte":  # the CRC no longer matches
        mid = len(payload) // 2
        bad = payload[:mid] + bytes([payload[mid] ^ 0x40]) + payload[mid + 1:]
        path.write_bytes(marshal.dumps((magic, ident, crc, bad)))
    elif kind == "wrong-shape":  # a valid file whose data are not tables
        junk = marshal.dumps((tables.FORMAT, ["x"], [{0: 99}], [], {}, {}, {}, None))
        path.write_bytes(marshal.dumps((magic, ident, zlib.crc32(junk), junk)))
    elif kind == "stale":  # another grammar's tables under this file name
        path.write_bytes(marshal.dumps((magic, ident.replace("grammar\n", "grammar\n// old\n"), crc, payload)))
    elif kind == "other-format":
        path.write_bytes(marshal.dumps(("hddl-tables-cache-0", ident, crc, payload)))


@pytest.mark.parametrize(
    "kind", ["empty", "garbage", "truncated", "flipped-byte", "wrong-shape", "stale", "other-format"]
)
def test_corrupt_or_stale_tables_are_rebuilt_and_replaced(xdg: Path, kind: str,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    good = core._load_parser()
    [path] = _tables_files(xdg)
    _corrupt(kind, path)
    again = core._load_parser()
    assert again.origin == "built"
    assert _tables_files(xdg) == [path]  # replaced in place, no temporary file left
    assert _payload(path)[1] == tables.identity(core.grammar_text(), dir(Builder))
    assert core._load_parser().origin == "cache"
    monkeypatch.setattr(core, "_PARSER", again)
    d = hddl.parse_domain("(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x)))")
    monkeypatch.setattr(core, "_PARSER", good)
    assert d == hddl.parse_domain("(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x)))")


def test_the_identity_follows_grammar_lark_python_and_callbacks(monkeypatch: pytest.MonkeyPatch) -> None:
    g = core.grammar_text()
    names = dir(Builder)
    a = tables.identity(g, names)
    assert a is not None and a.endswith(g)
    assert tables.identity(g, names) == a
    assert tables.identity(g + "\n// edited\n", names) != a
    assert tables.identity(g, [*names, "new_rule"]) != a
    import lark

    assert f"lark {lark.__version__} " in a
    assert f"python {sys.implementation.cache_tag} " in a
    monkeypatch.setattr(tables, "_lark_identity", lambda: "9.9.9 elsewhere")
    assert tables.identity(g, names) not in (a, None)
    monkeypatch.setattr(tables, "_lark_identity", lambda: None)
    assert tables.identity(g, names) is None  # no Lark found: no tables read


def test_cache_off_unwritable_and_unstorable_fall_back(xdg: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HDDL_NO_PARSER_CACHE", "1")
    assert core._load_parser().origin == "built-nocache"
    assert not xdg.exists()
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE")
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    p = core._load_parser()
    assert p.origin == "built-unstored"
    monkeypatch.setattr(core, "_PARSER", p)
    assert hddl.parse_domain("(define (domain d) (:action a))").actions[0].name == "a"


def test_a_callback_of_an_unknown_shape_is_run_but_not_stored(xdg: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lark, builder = core.build_parser(cache=False)
    callbacks = lark.parser.parser.parser.callbacks
    rule = next(r for r in callbacks if (r.alias or r.origin.name) == "predicate_decl")
    seen: list[int] = []
    original = callbacks[rule]

    def wrapped(children: list[Any]) -> Any:
        seen.append(len(children))
        return original(children)

    callbacks[rule] = wrapped
    t = tables.Tables.from_lark(lark, builder)
    assert t.raw == [wrapped]
    with pytest.raises(tables.Unstorable):
        t.data()
    monkeypatch.setattr(core, "_PARSER", core.Parser(t, builder, "lark", lark=lark))
    d = hddl.parse_domain("(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) :precondition (p ?x)))")
    assert d.predicates[0].name == "p" and seen == [4]

    def unstorable(self: tables.Tables) -> bytes:
        raise tables.Unstorable("test")

    monkeypatch.setattr(tables.Tables, "data", unstorable)
    assert core._load_parser().origin == "built-unstored"
    assert _tables_files(xdg) == []


def test_tables_file_name_and_format(xdg: Path) -> None:
    core._load_parser()
    [path] = _tables_files(xdg)
    ident = tables.identity(core.grammar_text(), dir(Builder))
    assert ident is not None
    assert cache.tables_file(ident) == path
    _magic, stored, crc, payload = _payload(path)
    assert stored == ident and zlib.crc32(payload) == crc
    assert cache.read_tables(ident) == payload
    assert cache.read_tables(ident + "x") is None
