"""Start-up laziness (issue 18): what a fresh process imports for ``import hddl``, ``hddl --help``,
``hddl check``, ``hddl plan`` and ``vision2htn --help`` -- module sets, not timings (speed is
measured by ``benchmarks/startup.py``).  Also the pieces that make it so: the AST's dataclasses
(:mod:`hddl.frozen`), the validator's graph algorithms (:mod:`hddl.validation.graphs`, checked
against networkx) and the CLI's choice of the one subcommand module to import."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import pickle
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import networkx as nx
import pytest

import hddl
from hddl.cli import SUBCOMMANDS, build_parser, chosen_command
from hddl.frozen import dataclass as frozen_dataclass
from hddl.validation import graphs

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = """(define (domain d) (:requirements :hierarchy :typing) (:types thing)
  (:predicates (done ?x - thing))
  (:task finish :parameters (?x - thing))
  (:method m :parameters (?x - thing) :task (finish ?x) :ordered-subtasks (and (act ?x)))
  (:action act :parameters (?x - thing) :precondition () :effect (done ?x)))"""
PROBLEM = """(define (problem p) (:domain d) (:objects a - thing)
  (:htn :ordered-subtasks (and (finish a))) (:init))"""
HEAVY = ("networkx", "pydantic", "lark", "numpy", "scipy", "cv2", "httpx")


def fresh(code: str, tmp: Path, env: dict[str, str] | None = None) -> tuple[set[str], str]:
    """Run `code` in a fresh interpreter (cwd `tmp`, environment `env`): the modules it
    imported and its stdout.  `code` leaves its output in the variable ``out``."""
    wrapper = f"{code}\nimport json, sys\nprint(json.dumps({{'modules': sorted(sys.modules), 'out': str(out)}}))\n"
    proc = subprocess.run([sys.executable, "-c", wrapper], cwd=tmp, capture_output=True, text=True,
                          timeout=120, check=False, env=env)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    return set(doc["modules"]), doc["out"]


def cli(module: str, argv: list[str]) -> str:
    """Code that runs a console command's ``main`` on `argv`, its output and status in ``out``."""
    return ("import contextlib, io\n"
            f"from {module} import main\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):\n"
            "    try:\n"
            f"        status = main({argv!r})\n"
            "    except SystemExit as e:\n"
            "        status = e.code\n"
            "out = f'{status}|{buf.getvalue()}'\n")


def loaded(modules: set[str], *prefixes: str) -> list[str]:
    return sorted(m for m in modules if any(m == p or m.startswith(p + ".") for p in prefixes))


def test_import_hddl_imports_no_module_of_the_package(tmp_path: Path) -> None:
    modules, out = fresh("import hddl\nout = len(dir(hddl))", tmp_path)
    assert loaded(modules, *HEAVY) == []
    assert loaded(modules, "hddl") == ["hddl"]
    assert int(out) == len(hddl.__all__) + 1


def test_the_api_loads_on_use_and_the_planner_only_for_plan(tmp_path: Path) -> None:
    code = (
        "import sys, hddl\n"
        f"d = hddl.parse_domain({DOMAIN!r})\n"
        f"p = hddl.parse_problem({PROBLEM!r})\n"
        "before = sorted(m for m in sys.modules if m.startswith(('hddl.planner', 'networkx', 'pydantic')))\n"
        "r = hddl.plan(d, p)\n"
        "out = [before, r.status.value, 'hddl.planner' in sys.modules, type(hddl.Domain).__name__,\n"
        "       hddl.ast.Domain is hddl.Domain]\n"
    )
    modules, out = fresh(code, tmp_path)
    assert out == str([[], "solved", True, "type", True])
    assert loaded(modules, "networkx", "pydantic") == []


def test_hddl_help_imports_no_subcommand(tmp_path: Path) -> None:
    modules, out = fresh(cli("hddl.cli", ["--help"]), tmp_path)
    status, text = out.split("|", 1)
    assert status == "0"
    for name in SUBCOMMANDS:
        assert name in text
    assert loaded(modules, *HEAVY) == []
    assert loaded(modules, "hddl") == ["hddl", "hddl.cli"]


def test_a_subcommand_help_imports_that_subcommand_only(tmp_path: Path) -> None:
    modules, out = fresh(cli("hddl.cli", ["fmt", "--help"]), tmp_path)
    assert out.startswith("0|") and "--check" in out
    assert "hddl.parsing.command_fmt" in modules
    for module, _ in SUBCOMMANDS.values():
        if module != "hddl.parsing.command_fmt":
            assert module not in modules


def test_hddl_check_imports_neither_networkx_nor_pydantic_nor_the_planner(tmp_path: Path) -> None:
    (tmp_path / "d.hddl").write_text(DOMAIN, encoding="utf-8")
    modules, out = fresh(cli("hddl.cli", ["check", "d.hddl"]), tmp_path)
    assert out.split("|", 1)[0] in ("0", "1"), out
    assert "d.hddl" in out or out.startswith("0|")
    assert loaded(modules, "networkx", "pydantic", "hddl.planner", "hddl.view", "hddl.lsp") == []


def test_hddl_check_with_a_warm_parser_cache_imports_no_lark(tmp_path: Path) -> None:
    """The parser's plain tables come from the per-user cache (hddl/parsing/tables.py): a valid
    domain is checked without importing Lark; the first run (cold cache) builds them with Lark.
    A syntax error loads Lark for its diagnostic."""
    (tmp_path / "d.hddl").write_text(DOMAIN, encoding="utf-8")
    (tmp_path / "bad.hddl").write_text(DOMAIN.replace("(:task finish", "(:task finish ?x"), encoding="utf-8")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    env.pop("HDDL_NO_PARSER_CACHE", None)
    code = cli("hddl.cli", ["check", "d.hddl"])
    cold, cold_out = fresh(code, tmp_path, env)
    warm, warm_out = fresh(code, tmp_path, env)
    assert "lark" in cold and list((tmp_path / "xdg" / "hddl").glob("tables-*.marshal"))
    assert warm_out == cold_out and warm_out.split("|", 1)[0] in ("0", "1"), warm_out
    assert loaded(warm, *HEAVY, "hddl.parsing.lark_build", "hddl.parsing.syntax_errors", "regex") == []
    bad, bad_out = fresh(cli("hddl.cli", ["check", "bad.hddl"]), tmp_path, env)
    assert bad_out.startswith("1|") and "H001" in bad_out, bad_out
    assert "lark" in bad


def test_a_command_freezes_the_heap_at_exit(tmp_path: Path) -> None:
    """The interpreter's last garbage collection would walk every object of the process: a
    command freezes them at exit (atexit runs last-in first-out, so a handler registered before
    the command sees the heap after the freeze)."""
    (tmp_path / "d.hddl").write_text(DOMAIN, encoding="utf-8")
    code = ("import atexit, gc, sys\n"
            "atexit.register(lambda: sys.stdout.write(f'frozen={gc.get_freeze_count()}'))\n"
            "from hddl.cli import main\n"
            "status = main(['check', 'd.hddl'])\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    frozen = int(proc.stdout.rsplit("frozen=", 1)[1])
    assert frozen > 1000


@pytest.mark.parametrize("search", [[], ["--search", "gbfs-rc"]], ids=["auto", "gbfs-rc"])
def test_hddl_plan_imports_neither_networkx_nor_pydantic(tmp_path: Path, search: list[str]) -> None:
    """... nor numpy: the relaxed composition imports it only for models with thousands of
    operators."""
    (tmp_path / "d.hddl").write_text(DOMAIN, encoding="utf-8")
    (tmp_path / "p.hddl").write_text(PROBLEM, encoding="utf-8")
    modules, out = fresh(cli("hddl.cli", ["plan", "d.hddl", "p.hddl", *search]), tmp_path)
    assert out.startswith("0|") and "act a" in out, out
    assert loaded(modules, "networkx", "pydantic", "numpy", "hddl.validation", "hddl.view") == []
    if search:
        assert "hddl.planner.relaxed" in modules


def test_vision2htn_help_imports_no_pipeline(tmp_path: Path) -> None:
    modules, out = fresh(cli("vision2htn.cli", ["--help"]), tmp_path)
    assert out.startswith("0|") and "evaluate-dir" in out
    assert loaded(modules, *HEAVY) == []
    assert loaded(modules, "vision2htn") == ["vision2htn", "vision2htn.cli"]
    assert loaded(modules, "hddl") == ["hddl", "hddl.cli"]


def test_the_chosen_command_is_the_first_positional() -> None:
    assert chosen_command([], SUBCOMMANDS) is None
    assert chosen_command(["--version"], SUBCOMMANDS) is None
    assert chosen_command(["--help", "check"], SUBCOMMANDS) == "check"
    assert chosen_command(["nonsense", "check"], SUBCOMMANDS) is None
    assert chosen_command(["view", "--help"], SUBCOMMANDS) == "view"
    # every subcommand's parser still builds, all at once (no `only`)
    parser = build_parser("hddl", "HDDL toolkit", SUBCOMMANDS)
    assert parser.parse_args(["plan", "d", "p"]).command == "plan"


def test_an_unknown_command_is_still_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    from hddl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["chekc", "d.hddl"])
    assert exc.value.code == 2
    assert "invalid choice: 'chekc'" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# hddl.frozen: the AST's classes are frozen, slotted dataclasses as the standard library makes


def test_ast_nodes_keep_their_dataclass_semantics() -> None:
    from hddl.ast import Atom, Const, Domain, Method, TaskNetwork, Var
    from hddl.source import Span

    span = Span("d.hddl", 1, 2, 1, 5)
    a, b = Atom("on", (Var("?x", span), Const("a")), span), Atom("on", (Var("?x"), Const("a")))
    assert a == b and hash(a) == hash(b) and a.span == span and b.span is None  # spans ignored
    assert a != Atom("on", (Var("?y"), Const("a"))) and a.__eq__(("on",)) is NotImplemented
    assert repr(Span("f", 1, 2, 3, 4)) == "Span(f:1:2-3:4)"  # own __repr__ kept
    assert repr(TaskNetwork()) == ("TaskNetwork(subtasks=(), ordering=(), constraints=None, "
                                   "ordered=False, causal_links=())")  # generated, spans left out
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.predicate = "off"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        del a.args  # type: ignore[misc]
    with pytest.raises(AttributeError):
        a.extra = 1  # type: ignore[attr-defined]
    assert not hasattr(a, "__dict__") and Atom.__slots__ == ("predicate", "args", "span")
    assert Atom.__match_args__ == ("predicate", "args", "span")
    assert dataclasses.is_dataclass(a) and Atom.__dataclass_params__.frozen  # type: ignore[attr-defined]
    assert [f.name for f in dataclasses.fields(Atom)] == ["predicate", "args", "span"]
    assert dataclasses.replace(a, predicate="off") == Atom("off", b.args)
    assert dataclasses.asdict(Var("?x")) == {"name": "?x", "span": None}
    m = Method("m", (), "t", ())
    assert m.network is Method("n", (), "t", ()).network  # the default is one shared instance
    d = hddl.parse_domain(DOMAIN)
    for clone in (pickle.loads(pickle.dumps(d)), copy.deepcopy(d), copy.copy(d)):
        assert clone == d and hash(clone) == hash(d) and clone.span == d.span
    assert isinstance(d, Domain) and Domain._repr_html_  # type: ignore[attr-defined]


def test_frozen_dataclass_supports_defaults_factories_keywords_and_post_init() -> None:
    seen: list[int] = []

    @frozen_dataclass(frozen=True, slots=True)
    class Box:
        """A test class."""

        size: int
        tags: tuple[str, ...] = dataclasses.field(default_factory=tuple)
        note: str = dataclasses.field(default="", compare=False, repr=False)
        extra: list[int] = dataclasses.field(default_factory=list, compare=False, kw_only=True)

        def __post_init__(self) -> None:
            seen.append(self.size)

    b = Box(1, note="x", extra=[2])
    assert (b.tags, b.note, b.extra, seen) == ((), "x", [2], [1])
    assert repr(b).endswith(".<locals>.Box(size=1, tags=(), extra=[2])")  # the qualname, as the stdlib
    assert b == Box(1) and Box(1).extra is not Box(1).extra
    with pytest.raises(TypeError):
        Box(1, (), "", [])  # type: ignore[call-arg]  # extra is keyword-only
    made = len(seen)
    clone = copy.deepcopy(b)  # __reduce_ex__ and __setstate__, as pickle (a local class cannot be)
    assert clone == b and clone.extra == [2] and clone.extra is not b.extra
    assert len(seen) == made  # restored, not constructed: no __post_init__, as the stdlib


def test_frozen_dataclass_refuses_what_it_does_not_make() -> None:
    with pytest.raises(TypeError, match="slotted dataclasses only"):
        frozen_dataclass(frozen=True)
    with pytest.raises(TypeError, match="Cannot overwrite attribute __setattr__"):

        @frozen_dataclass(frozen=True, slots=True)
        class Bad:
            x: int

            def __setattr__(self, name: str, value: object) -> None:
                pass


@pytest.mark.parametrize("make", [dataclasses.dataclass, frozen_dataclass], ids=["stdlib", "hddl.frozen"])
def test_slotted_mutable_dataclass_is_as_the_standard_library_makes_it(make: Any) -> None:
    """``hddl.frozen.dataclass(slots=True)`` (not frozen): each behaviour checked on the standard
    library's class and on ours alike."""

    @make(slots=True)
    class Cell:
        value: int
        items: list[Any] = dataclasses.field(default_factory=list)
        note: str = dataclasses.field(default="", compare=False)

        def __post_init__(self) -> None:
            self.value += 0

    new: Any = Cell  # the checker does not see `make` as a dataclass decorator
    c = new(1)
    c.items.append(c)  # a cycle: the repr says '...'
    c.value = 5  # not frozen
    assert repr(c).endswith("Cell(value=5, items=[...], note='')")
    assert c == new(5, [c]) and c != new(5) and new(1, note="a") == new(1)
    assert Cell.__hash__ is None  # eq without frozen: unhashable
    with pytest.raises(TypeError):
        hash(c)
    with pytest.raises(AttributeError):
        c.extra = 1  # type: ignore[attr-defined]
    assert Cell.__slots__ == ("value", "items", "note") and Cell.__match_args__ == ("value", "items", "note")
    assert not Cell.__dataclass_params__.frozen and Cell.__dataclass_params__.eq  # type: ignore[attr-defined]
    d = new(2, [3])
    assert copy.deepcopy(d) == d and dataclasses.replace(d, value=3) == new(3, [3])
    assert dataclasses.asdict(d) == {"value": 2, "items": [3], "note": ""}
    assert Cell.__doc__ == "Cell(value: 'int', items: 'list[Any]' = <factory>, note: 'str' = '')"

    @make(slots=True)
    class Keyed:
        k: int

        def __hash__(self) -> int:
            return self.k

    assert hash(Keyed(7)) == 7  # type: ignore[call-arg]  # its own hash is kept


def test_generated_code_is_cached_and_a_bad_file_compiled_again(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from hddl import frozen

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("HDDL_NO_PARSER_CACHE", raising=False)
    source = "\n".join(f"def _init_{i}(self):\n    return {i}" for i in range(frozen._CACHE_FROM))
    code = frozen._compiled(source, "<test>", frozen._CACHE_FROM)
    [path] = (tmp_path / "xdg" / "hddl").glob("frozen-*.marshal")
    again = frozen._compiled(source, "<test>", frozen._CACHE_FROM)
    assert again == code and again is not code  # read back, not compiled
    ns: dict[str, Any] = {}
    exec(again, ns)
    assert ns["_init_1"](None) == 1
    for bad in (b"", b"\x00garbage", path.read_bytes()[:40]):
        path.write_bytes(bad)
        assert frozen._compiled(source, "<test>", frozen._CACHE_FROM) == code
        assert frozen._compiled(source, "<test>", frozen._CACHE_FROM) == code  # the file replaced
    other = source.replace("return 1", "return 11")
    assert frozen._compiled(other, "<test>", frozen._CACHE_FROM) != code
    monkeypatch.setenv("HDDL_NO_PARSER_CACHE", "1")
    for p in (tmp_path / "xdg" / "hddl").glob("frozen-*.marshal"):
        p.unlink()
    assert frozen._compiled(source, "<test>", frozen._CACHE_FROM) == code
    assert list((tmp_path / "xdg" / "hddl").glob("frozen-*.marshal")) == []  # the cache is off


# --------------------------------------------------------------------------------------------
# hddl.validation.graphs against networkx (what the validator used before)


def _random_graph(seed: int) -> tuple[graphs.Graph[int], nx.DiGraph]:
    rng = random.Random(seed)
    n = rng.randint(1, 12)
    ours: graphs.Graph[int] = graphs.Graph()
    theirs = nx.DiGraph()
    for _ in range(rng.randint(0, 3 * n)):
        u, v = rng.randrange(n), rng.randrange(n)
        ours.add_edge(u, v)
        theirs.add_edge(u, v)
    return ours, theirs


@pytest.mark.parametrize("seed", range(60))
def test_graph_algorithms_agree_with_networkx(seed: int) -> None:
    ours, theirs = _random_graph(seed)
    assert list(ours.edges) == list(theirs.edges)
    try:
        expected = [(u, v) for u, v in nx.find_cycle(theirs)]
    except nx.NetworkXNoCycle:
        expected = None
    assert graphs.find_cycle(ours) == expected
    assert sorted(map(sorted, graphs.strongly_connected_components(ours))) == sorted(
        map(sorted, nx.strongly_connected_components(theirs)))
    for node in theirs.nodes:
        assert graphs.descendants(ours, node) == nx.descendants(theirs, node) | {node}


def test_graph_algorithms_need_no_recursion_on_a_deep_chain() -> None:
    g: graphs.Graph[int] = graphs.Graph()
    for i in range(20_000):
        g.add_edge(i, i + 1)
    g.add_edge(20_000, 0)
    cycle = graphs.find_cycle(g)
    assert cycle is not None and len(cycle) == 20_001 and cycle[0] == (0, 1)
    assert [len(c) for c in graphs.strongly_connected_components(g)] == [20_001]
    assert len(graphs.descendants(g, 5)) == 20_001
