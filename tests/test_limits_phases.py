"""Limits that hold in every phase of a planner run, parsing included (issue 12, section 3).

The parser reports its work to the limits in force (``hddl.parsing.limits``) from inside each
of its loops, so a deadline or a memory budget stops it there, not when it returns; ``hddl.plan``
and ``hddl plan`` then name the phase.  No verdict here depends on the machine's speed: a
deadline that has already passed, a clock that jumps only while one phase runs (a fake clock
injected into ``hddl.planner.limits``), limits that stop at one named loop, memory readings
that grow by the read, or a real run in a child process whose verdict depends on memory only.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import subprocess
import sys
import textwrap
import traceback
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from unittest import mock

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hddl
from hddl.cli import main
from hddl.parsing import lexer
from hddl.parsing.core import parse_source
from hddl.planner import PlanStatus, plan
from hddl.planner import limits as limits_mod
from hddl.planner.limits import Limits, Stop
from hddl.runtime import limits_in_force, under_limits
from hddl.source import Source

FIX = Path(__file__).parent / "fixtures" / "planner"
BLOCKS = Path(__file__).parent.parent / "examples" / "blocksworld"


def big_domain(target: int, *, error: bool = False) -> str:
    """A domain of about ``target`` characters: tasks, methods with preconditions, subtasks and
    orderings, comments; with ``error`` one stray word in the last method (recovery runs)."""
    parts = ["(define (domain gen) (:requirements :hierarchy :typing :negative-preconditions)",
             "  (:types block)",
             "  (:predicates (on ?a ?b - block) (clear ?b - block) (holding ?b - block))"]
    size = sum(map(len, parts))
    i = 0
    while size < target:
        chunk = (
            f"  ; task {i}\n  (:task t{i} :parameters (?a ?b - block))\n"
            f"  (:method m{i} :parameters (?a ?b ?c - block) :task (t{i} ?a ?b)\n"
            f"    :precondition (and (clear ?a) (not (on ?a ?b)) (on ?a ?c))\n"
            f"    :subtasks (and (s1 (pick ?a ?c)) (s2 (stack ?a ?b))) :ordering (and (< s1 s2)))"
        )
        parts.append(chunk)
        size += len(chunk)
        i += 1
    if error:
        parts.append("  (:method bad :parameters (?a ?b - block) :task (t0 ?a ?b)"
                     " :precondition (and (clear ?a) banana) :ordered-subtasks (and (pick ?a ?b)))")
    parts.append("  (:action pick :parameters (?a ?c - block) :precondition (clear ?a)"
                 " :effect (and (holding ?a) (not (on ?a ?c))))")
    parts.append("  (:action stack :parameters (?a ?b - block) :precondition (holding ?a)"
                 " :effect (and (on ?a ?b) (not (holding ?a))))\n)\n")
    return "\n".join(parts)


def big_problem(objects: int) -> str:
    objs = " ".join(f"b{i}" for i in range(objects))
    init = " ".join(f"(clear b{i}) (on b{i} b{(i + 1) % objects})" for i in range(objects))
    return (f"(define (problem q) (:domain gen) (:objects {objs} - block)"
            f" (:htn :ordered-subtasks (t0 b0 b1)) (:init {init}))\n")


@functools.lru_cache(maxsize=4)
def n_tokens(text: str) -> int:
    return len(lexer.tokenize(text).values)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("big")
    out = {
        "domain": tmp / "domain.hddl",  # about 2 MB
        "small": tmp / "small.hddl",
        "problem": tmp / "problem.hddl",  # 3,000 objects, 6,000 facts: :objects and :init
        "small-problem": tmp / "small-problem.hddl",
    }
    out["domain"].write_text(big_domain(2_000_000))
    out["small"].write_text(big_domain(2_000))
    out["problem"].write_text(big_problem(3_000))
    out["small-problem"].write_text(big_problem(3))
    return out


class AtLoop(Limits):
    """Limits whose deadline passes when the parser's loop ``function`` (of a file ending in
    ``module``) reports work: proves that this loop reports, and that its Stop gets out."""

    __slots__ = ("calls", "function", "module")

    def __init__(self, module: str, function: str) -> None:
        super().__init__()
        self.module, self.function = module, function
        self.calls = 0

    def work(self, units: int) -> None:
        code = sys._getframe(1).f_code
        if code.co_name == self.function and code.co_filename.replace("\\", "/").endswith(self.module):
            self.calls += 1
            raise Stop("timeout")
        super().work(units)


def _frames(exc: BaseException) -> list[tuple[str, str]]:
    return [(Path(f.filename).name, f.name) for f in traceback.extract_tb(exc.__traceback__)]


# ------------------------------------------------------------------ the tokenizer's chunks


class _Null:
    def work(self, units: int) -> None:
        pass


_PIECES = ["(", ")", " ", "\n", "\r\n", "\t", "a", "b-c", "-", "-T", "=?x", "=", "?y", "-1.5",
           ";c (x)\n", "; z", ";", "\ufeff", "é", "\x01"]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(_PIECES), max_size=80), st.integers(1, 12))
def test_the_tokenizer_gives_the_same_tokens_chunk_by_chunk(pieces: list[str], chunk: int) -> None:
    """With limits in force the text is split a chunk at a time (at a delimiter, never inside
    a comment): the tokens, offsets and comments are those of the one-piece split."""
    text = "".join(pieces)
    plain = lexer.tokenize(text)
    with mock.patch.object(lexer, "TEXT_CHUNK", chunk), under_limits(_Null()):
        chunked = lexer.tokenize(text)
    assert chunked == plain


def test_parsing_under_limits_changes_nothing(files: dict[str, Path]) -> None:
    """The slabs and reports change no node, span, comment or diagnostic: clean files (the
    driver, the fast path), a file with an error (Lark's driver, recovery)."""
    texts = [files["small"].read_text(), files["small-problem"].read_text(), big_domain(50_000),
             big_domain(50_000, error=True), (BLOCKS / "domain.hddl").read_text(),
             big_problem(2_000)]
    for text in texts:
        plain = hddl.load(text)
        lim = Limits(deadline=float("inf"), memory_mb=1e9)
        limited = hddl.load(text, limits=lim)
        assert limited.node == plain.node
        assert [str(d) for d in limited.report] == [str(d) for d in plain.report]
        assert lim.work_done >= n_tokens(text)  # every token was reported (re-reads add)
        # Lark's own driver throughout: its lexer hands the tokens out in slabs
        lark_plain = parse_source(Source(text), use_driver=False)
        with under_limits(Limits(deadline=float("inf"))):
            lark_limited = parse_source(Source(text), use_driver=False)
        assert lark_limited.node == lark_plain.node == plain.node
        assert [str(d) for d in lark_limited.report] == [str(d) for d in lark_plain.report]
    assert limits_in_force() is None  # load(limits=) left nothing behind


# ------------------------------------------------------------------ every loop of the parser


@pytest.mark.parametrize(
    ("what", "module", "function"),
    [
        ("domain", "parsing/lexer.py", "_chunked"),  # the tokenizer
        ("domain", "parsing/lexer.py", "tokenize"),  # its comment pass
        ("domain", "parsing/reader.py", "scan_body"),  # the split into forms
        ("domain", "parsing/driver.py", "parse"),  # the LALR loop over the whole file
        ("problem", "parsing/fast.py", "_init"),
        ("problem", "parsing/fast.py", "_objects"),
        ("nested", "parsing/reader.py", "scan_form"),  # a form nested too deep, token by token
        ("error", "parsing/lexer.py", "_lex_in_slabs"),  # Lark's driver on the form with the error
        ("error", "parsing/recovery.py", "_parse"),  # the repairs tried
        ("controls", "parsing/characters.py", "character_errors"),
        ("domain", "parsing/comments.py", "attach_comments"),
    ],
)
def test_each_loop_of_the_parser_stops_at_the_limit(
    files: dict[str, Path], what: str, module: str, function: str
) -> None:
    text = {
        "domain": lambda: files["domain"].read_text(),
        "problem": lambda: files["problem"].read_text(),
        "nested": lambda: "(define (domain d) (:predicates " + "(and " * 5_000 + ")))",
        # a big form with a stray word at its end, then a method with one
        "error": lambda: big_domain(20_000, error=True).replace(
            "(:predicates", "(:predicates " + "(p ?x) " * 3_000 + "banana ", 1),
        "controls": lambda: "(define (domain d)\n" + "; \x01\n" * 5_000 + ")",
    }[what]()
    lim = AtLoop(module, function)
    with pytest.raises(Stop) as info:
        hddl.load(text, limits=lim)
    assert info.value.outcome == "timeout" and lim.calls == 1
    assert (Path(module).name, function) in _frames(info.value)


def test_a_stop_inside_the_examples_parse_gets_out(monkeypatch: pytest.MonkeyPatch) -> None:
    """The hint of a syntax error comes from parsing example mistakes (``example_label``); a
    limit hit there is not taken for a broken example."""
    monkeypatch.setattr(lexer, "EVERY", 1)  # Lark's lexer reports every 4 tokens

    class InExamples(Limits):
        __slots__ = ()

        def work(self, units: int) -> None:
            frame: FrameType | None = sys._getframe(1)
            while frame is not None:
                if frame.f_code.co_name == "parse_example":
                    raise Stop("memout")
                frame = frame.f_back
            super().work(units)

    from hddl.parsing import syntax_errors

    syntax_errors._EXAMPLE_CACHE.clear()
    with pytest.raises(Stop) as info:
        hddl.load("(define (domain d) (:predicates (?x)))", limits=InExamples())
    assert info.value.outcome == "memout"


def test_an_expired_deadline_stops_the_parser_early(files: dict[str, Path]) -> None:
    """A 2 MB domain with a deadline that has passed: the parser stops at its first report,
    a few thousand tokens in, not after reading the file."""
    lim = Limits(deadline=0.0)
    with pytest.raises(Stop) as info:
        hddl.parse_domain(files["domain"], limits=lim)
    assert info.value.outcome == "timeout"
    assert 0 < lim.work_done < n_tokens(files["domain"].read_text()) / 50


def _count_reports(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The work done at each report of the run (Limits.work spied on)."""
    seen: list[int] = []
    original = Limits.work

    def spy(self: Limits, units: int) -> None:
        seen.append(self.work_done + units)
        original(self, units)

    monkeypatch.setattr(Limits, "work", spy)
    return seen


@pytest.mark.parametrize("insertion", [False, True])
def test_plan_stops_while_parsing_a_big_file(
    files: dict[str, Path], monkeypatch: pytest.MonkeyPatch, insertion: bool
) -> None:
    seen = _count_reports(monkeypatch)
    r = plan(files["domain"], files["small-problem"], timeout=0, insertion=insertion)
    assert r.status is PlanStatus.TIMEOUT and r.message == "timeout while parsing"
    assert seen and max(seen) < n_tokens(files["domain"].read_text()) / 50


def test_plan_memout_while_parsing_stops_the_parser(
    files: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Memory that grows by 1 MiB a reading: a budget of 10 MiB ends in MEMOUT while parsing
    after 11 readings, long before the end of the 2 MB file."""
    readings = iter(range(100, 10_000))
    monkeypatch.setattr(limits_mod, "resident_mb", lambda: float(next(readings)))
    seen = _count_reports(monkeypatch)
    r = plan(files["domain"], files["small-problem"], timeout=None, memory_mb=10)
    assert r.status is PlanStatus.MEMOUT
    assert r.message == "memory limit of 10 MiB exceeded while parsing"
    assert max(seen) < n_tokens(files["domain"].read_text()) / 5


def test_reports_get_finer_near_the_memory_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """The clock and the memory every 4,096 units of work, every 256 past three quarters of
    the memory budget."""
    used = [0.0]
    reads: list[int] = []
    lim = Limits(memory_mb=100)

    def reading() -> float:
        reads.append(lim.work_done)
        return lim.memory_base + used[0]

    monkeypatch.setattr(limits_mod, "resident_mb", reading)
    for _ in range(64):
        lim.work(256)
    assert reads == [4_096, 8_192, 12_288, 16_384]
    used[0] = 80.0
    reads.clear()
    for _ in range(64):
        lim.work(256)
    assert reads[:3] == [20_480, 20_736, 20_992] and len(reads) == 49
    used[0] = 101.0
    with pytest.raises(Stop):
        lim.work(256)


def test_memory_budget_holds_while_parsing_for_real(tmp_path: Path) -> None:
    """A real run into its budget while parsing a 4 MB domain: MEMOUT while parsing, the
    growth within 10 % of the budget (the verdict depends on memory, not on time)."""
    if not Path("/proc/self/clear_refs").exists():
        pytest.skip("needs Linux's /proc/self/clear_refs to measure the peak of one call")
    path = tmp_path / "domain.hddl"
    path.write_text(big_domain(4_000_000))
    (tmp_path / "p.hddl").write_text(big_problem(3))
    script = textwrap.dedent(
        f"""
        import hddl
        from hddl.planner import plan
        from hddl.planner.limits import resident_mb
        hddl.parse_domain("(define (domain warm) (:predicates (p)))")  # the parser is built
        base = resident_mb()
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        r = plan({str(path)!r}, {str(tmp_path / "p.hddl")!r}, timeout=None, memory_mb=40)
        with open("/proc/self/status", encoding="ascii") as f:
            peak = next(int(l.split()[1]) / 1024 for l in f if l.startswith("VmHWM:"))
        print(r.status.value, r.message.endswith("while parsing"), round((peak - base) / 40, 3))
        """
    )
    # a guard against a hang only
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=1_800, check=True).stdout.split()
    assert out[:2] == ["memout", "True"]
    assert float(out[2]) <= 1.10


# ------------------------------------------------------------------ every phase, by a fake clock


def _clock_passing_in(part: str) -> Callable[[], float]:
    """A clock for ``hddl.planner.limits``: 0 (long before any real deadline), except when
    the loop that reads it (the caller of ``Limits``) is in ``part``: there the deadline has
    long passed.  The first reading, where a run sets its deadline, is 0 wherever it is made."""
    readings = 0

    def monotonic() -> float:
        nonlocal readings
        readings += 1
        if readings == 1:
            return 0.0
        frame: FrameType | None = sys._getframe(1)
        while frame is not None and frame.f_code.co_filename.replace("\\", "/").endswith("planner/limits.py"):
            frame = frame.f_back
        if frame is not None and part in frame.f_code.co_filename.replace("\\", "/"):
            return 1e12
        return 0.0

    return monotonic


@pytest.mark.parametrize(
    ("phase", "part", "message"),
    [
        ("parsing", "hddl/parsing/", "timeout while parsing"),
        ("grounding", "planner/grounding/", "timeout while grounding"),
        ("searching", "planner/search.py", "no plan found within 60 s"),
    ],
)
def test_the_deadline_passing_in_one_phase_stops_that_phase(
    files: dict[str, Path], monkeypatch: pytest.MonkeyPatch, phase: str, part: str, message: str
) -> None:
    monkeypatch.setitem(limits_mod.CLOCKS, "wall", _clock_passing_in(part))
    d, p = {
        "parsing": (files["domain"], files["small-problem"]),
        "grounding": (files["small"], files["problem"]),  # 3,000 objects to join over
        "searching": (FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl"),
    }[phase]
    r = plan(d, p, timeout=60)
    assert r.status is PlanStatus.TIMEOUT and r.message == message
    # the phases before the one stopped are complete (the search may stop at its first reading)
    assert (r.stats.ground_actions > 0) is (phase == "searching")


def test_insertion_search_stops_at_the_deadline(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(limits_mod.CLOCKS, "wall", _clock_passing_in("planner/insertion.py"))
    r = plan(FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl", timeout=60, insertion=True)
    assert r.status is PlanStatus.TIMEOUT and r.stats.nodes_expanded > 0


# ------------------------------------------------------------------ the command line


def _cli(argv: list[str]) -> tuple[int, dict[str, object], str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["plan", *argv, "--format", "json"])
    return code, json.loads(out.getvalue()), err.getvalue()


def test_cli_timeout_covers_parsing(files: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    """``hddl plan --timeout`` counts from the start of the command: with no time at all the
    2 MB domain is not read to its end (the command used to parse before the clock started)."""
    seen = _count_reports(monkeypatch)
    code, doc, _ = _cli([str(files["domain"]), str(files["small-problem"]), "--timeout", "0"])
    assert code == 1 and doc["status"] == "timeout" and doc["message"] == "timeout while parsing"
    assert max(seen) < n_tokens(files["domain"].read_text()) / 50


def test_cli_memory_limit_covers_parsing(files: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    readings = iter(range(100, 10_000))
    monkeypatch.setattr(limits_mod, "resident_mb", lambda: float(next(readings)))
    code, doc, _ = _cli([str(files["domain"]), str(files["small-problem"]), "--memory-mb", "120",
                         "--timeout", "3600"])
    assert code == 1 and doc["status"] == "memout"
    assert doc["message"] == "the process's memory limit of 120 MiB was exceeded while parsing"


def goal_problem_file(tmp: Path, blocks: int) -> Path:
    """A PDDL Blocksworld problem whose goal maps many atoms onto tasks (a big goal problem)."""
    names = [f"b{i}" for i in range(blocks)]
    init = " ".join(f"(on-table {b}) (clear {b})" for b in names)
    goal = " ".join(f"(on {a} {b})" for a, b in zip(names[1:], names, strict=False))
    path = tmp / "tower.pddl"
    path.write_text(f"(define (problem tower) (:domain blocksworld) (:objects {' '.join(names)} - block)"
                    f" (:init (hand-empty) {init}) (:goal (and {goal})))\n")
    return path


@pytest.mark.parametrize("limit", ["timeout", "memout"])
def test_cli_limits_cover_building_the_goal_problem(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, limit: str
) -> None:
    problem = goal_problem_file(tmp_path, 300)
    argv = [str(BLOCKS / "domain.hddl"), str(problem), "--tasks", str(BLOCKS / "tasks.pddl")]
    if limit == "timeout":
        monkeypatch.setitem(limits_mod.CLOCKS, "wall", _clock_passing_in("hddl/goals.py"))
        argv += ["--timeout", "60"]
        expected = "timeout while building the goal problem"
    else:
        def reading() -> float:
            return 1_000.0 if "hddl/goals.py" in _caller_files() else 100.0

        monkeypatch.setattr(limits_mod, "resident_mb", reading)
        argv += ["--memory-mb", "500", "--timeout", "3600"]
        expected = "the process's memory limit of 500 MiB was exceeded while building the goal problem"
    code, doc, _ = _cli(argv)
    assert code == 1 and doc["status"] == limit and doc["message"] == expected


def _caller_files() -> str:
    frame: FrameType | None = sys._getframe(2)
    names: list[str] = []
    while frame is not None:
        names.append(frame.f_code.co_filename.replace("\\", "/"))
        frame = frame.f_back
    return " ".join(names)


def test_cli_without_limits_hit_still_plans(tmp_path: Path) -> None:
    """The same goal problem with time to spare is solved; the command's time counts reading."""
    problem = goal_problem_file(tmp_path, 6)
    code, doc, _ = _cli([str(BLOCKS / "domain.hddl"), str(problem), "--tasks",
                         str(BLOCKS / "tasks.pddl"), "--timeout", "600"])
    assert code == 0 and doc["status"] == "solved"
    stats = doc["stats"]
    assert isinstance(stats, dict)
    assert stats["time_total"] >= stats["extra"]["time_read"] > 0


def test_python_out_of_memory_while_parsing_is_a_memout(monkeypatch: pytest.MonkeyPatch) -> None:
    def exhausted(text: str) -> lexer.Tokens:
        raise MemoryError

    monkeypatch.setattr(sys.modules["hddl.parsing.core"], "tokenize", exhausted)
    for insertion in (False, True):
        r = plan(FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl", insertion=insertion)
        assert r.status is PlanStatus.MEMOUT and r.message == "out of memory while parsing"


@pytest.mark.parametrize("encoding", ["latin-1", "utf-16"])
def test_decoding_a_file_of_bad_bytes_stops_at_the_limit(tmp_path: Path, encoding: str) -> None:
    """Reading is inside the limits too: the bytes that are not valid in the file's encoding
    are collected one by one, and that loop reports to the limits in force."""
    path = tmp_path / "d.hddl"
    text = "(define (domain d) " + "; caf\xe9\n" * 10_000 + ")"
    data = text.encode("latin-1") if encoding == "latin-1" else text.encode("utf-16").replace(
        "\xe9".encode("utf-16-le"), b"\x00\xd8")  # a lone surrogate: U+FFFD when decoded
    path.write_bytes(data)
    lim = AtLoop("hddl/source.py", "decode")
    with pytest.raises(Stop):
        hddl.load(path, limits=lim)
    assert lim.calls == 1
    assert len(hddl.load(path).source.invalid) == 10_000  # without limits: every one kept
