"""Limits that hold (issue 12): the deadline and the memory limit are read inside every long
loop of every grounding pass, the join order is not quadratic, and node budgets make verdicts
independent of the machine.  No assertion here depends on the machine's speed: a deadline is
simulated by a step count, memory by a patched reading (and one real run in a subprocess,
whose verdict depends on memory only)."""

from __future__ import annotations

import itertools
import random
import subprocess
import sys
import textwrap
import traceback
from pathlib import Path
from types import FrameType

import pytest

import hddl
from hddl.planner import PlanStatus, plan
from hddl.planner import limits as limits_mod
from hddl.planner.grounding import GroundTimeout, ground
from hddl.planner.grounding.core import _join_order, _Literal, _Relation
from hddl.planner.limits import Limits, Stop

FIX = Path(__file__).parent / "fixtures" / "planner"


class Expiring(Limits):
    """A deadline that passes after ``after`` grounding steps: deterministic, unlike a clock."""

    __slots__ = ("after",)

    def __init__(self, after: int) -> None:
        super().__init__()
        self.after = after

    def step(self) -> None:
        super().step()
        if self.steps > self.after:
            raise Stop("timeout")


def subtasks_domain(n: int) -> tuple[hddl.Domain, hddl.Problem]:
    subs = " ".join(f"(a ?x{i % 2})" for i in range(n))
    d = hddl.parse_domain(
        "(define (domain d) (:predicates (p ?x)) (:task t)"
        f" (:method m :parameters (?x0 ?x1) :task (t) :ordered-subtasks (and {subs}))"
        " (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))"
    )
    p = hddl.parse_problem(
        "(define (problem q) (:domain d) (:objects o0 o1 o2) (:htn :ordered-subtasks (t))"
        " (:init (p o0) (p o1) (p o2)))"
    )
    return d, p


def wide_action(params: int, objects: int) -> tuple[hddl.Domain, hddl.Problem]:
    ps = " ".join(f"?x{i}" for i in range(params))
    d = hddl.parse_domain(
        f"(define (domain d) (:predicates (p ?x)) (:task t)"
        f" (:method m :parameters ({ps}) :task (t) :ordered-subtasks (a {ps}))"
        f" (:action a :parameters ({ps}) :precondition () :effect (p ?x0)))"
    )
    objs = " ".join(f"o{i}" for i in range(objects))
    p = hddl.parse_problem(
        f"(define (problem q) (:domain d) (:objects {objs}) (:htn :ordered-subtasks (t)) (:init))"
    )
    return d, p


def self_reference_domain(n: int) -> tuple[hddl.Domain, hddl.Problem]:
    """A method whose ``n`` subtasks are all its own task (the issue's "million
    self-references", scaled down): unsolvable, and every subtask is joined."""
    subs = " ".join(f"(t{i} (t ?x))" for i in range(n))
    d = hddl.parse_domain(
        "(define (domain d) (:requirements :hierarchy) (:predicates (p ?x)) (:task t :parameters (?x))"
        f" (:method m :parameters (?x) :task (t ?x) :subtasks (and {subs}))"
        " (:method base :parameters (?x) :task (t ?x) :ordered-subtasks (a ?x))"
        " (:action a :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))"
    )
    p = hddl.parse_problem(
        "(define (problem q) (:domain d) (:objects o0 o1) (:htn :ordered-subtasks (t o0)) (:init (p o1)))"
    )
    return d, p


def chain_domain(n: int) -> tuple[hddl.Domain, hddl.Problem]:
    """Reachability needs ``n`` rounds (each step enables the next), pruning walks ``n`` tasks."""
    objs = " ".join(f"o{i}" for i in range(n))
    nxt = " ".join(f"(next o{i} o{i + 1})" for i in range(n - 1))
    d = hddl.parse_domain(
        "(define (domain d) (:predicates (at ?x) (next ?x ?y)) (:task go :parameters (?x))"
        " (:method step :parameters (?x ?y) :task (go ?x) :ordered-subtasks (and (move ?x ?y) (go ?y)))"
        " (:method stop :parameters (?x) :task (go ?x) :ordered-subtasks ())"
        " (:action move :parameters (?x ?y) :precondition (and (at ?x) (next ?x ?y))"
        "  :effect (and (not (at ?x)) (at ?y))))"
    )
    p = hddl.parse_problem(
        f"(define (problem q) (:domain d) (:objects {objs}) (:htn :ordered-subtasks (go o0))"
        f" (:init (at o0) {nxt}))"
    )
    return d, p


def _stop_frames(exc: BaseException) -> traceback.StackSummary:
    """Where the limit was hit (the Stop that the grounder turned into its own exception)."""
    assert isinstance(exc.__context__, Stop)
    return traceback.extract_tb(exc.__context__.__traceback__)


def _steps(d: hddl.Domain, p: hddl.Problem) -> int:
    lim = Limits()
    ground(d, p, limits=lim)
    return lim.steps


# ------------------------------------------------------------------ the deadline in every pass


@pytest.mark.parametrize(
    ("case", "module"),
    [
        ("subtasks", "methods"),  # a method with 8,000 subtasks: the join over 8,000 literals
        ("wide", "core"),  # an 8-parameter action over 30 objects: the join enumerates
        ("chain", "reachability"),
        ("self-references", "methods"),  # 5,000 subtasks naming the method's own task
    ],
)
def test_the_deadline_stops_each_pass_inside_its_loop(case: str, module: str) -> None:
    d, p = {"subtasks": lambda: subtasks_domain(8_000), "wide": lambda: wide_action(8, 30),
            "chain": lambda: chain_domain(300),
            "self-references": lambda: self_reference_domain(5_000)}[case]()
    lim = Expiring(after=2_000)
    with pytest.raises(GroundTimeout) as info:
        ground(d, p, limits=lim)
    # it stopped at the very step the simulated deadline passed, inside that pass's loop
    assert lim.steps == 2_001
    frames = [f.filename for f in _stop_frames(info.value)]
    assert any(f.endswith(f"grounding/{module}.py") for f in frames), frames


def test_every_pass_counts_steps() -> None:
    """Pruning and building count steps too: the deadline can pass in any of them."""
    d, p = chain_domain(40)
    total = _steps(d, p)
    seen: set[str] = set()
    for after in range(0, total, max(1, total // 60)):
        lim = Expiring(after)
        try:
            ground(d, p, limits=lim)
        except GroundTimeout as exc:
            tb = _stop_frames(exc)
            seen |= {Path(f.filename).stem for f in tb if "grounding" in f.filename}
    assert {"reachability", "actions", "methods", "build", "pruning"} <= seen


def test_join_order_is_linearithmic() -> None:
    """The greedy join order was chosen in quadratic time (43 s for 8,000 subtasks); now the
    steps grow like n log n: doubling the subtasks at most a little more than doubles them."""
    small = _steps(*subtasks_domain(2_000))
    big = _steps(*subtasks_domain(8_000))
    assert big < 4.6 * small


def test_self_references_are_grounded_in_linear_steps() -> None:
    """A method with n self-referencing subtasks (the issue's million ran past 180 s): the
    grounding steps grow linearly, so the deadline, read every 256 steps, is met."""
    small = _steps(*self_reference_domain(1_000))
    big = _steps(*self_reference_domain(4_000))
    assert big < 4.4 * small


def _reference_order(literals: list[_Literal], relations: dict[str, _Relation], bound: list[bool]) -> list[int]:
    """The original greedy choice, written plainly (quadratic)."""
    is_bound = list(bound)
    remaining = list(range(len(literals)))
    out = []
    while remaining:
        best = min(
            remaining,
            key=lambda i: (
                -sum(1 for t in literals[i].terms if t[0] == "c" or is_bound[t[1]]),
                len(relations[literals[i].rel]) if literals[i].rel in relations else 0,
            ),
        )
        remaining.remove(best)
        out.append(best)
        for t in literals[best].terms:
            if t[0] == "v":
                is_bound[t[1]] = True
    return out


def test_join_order_is_the_greedy_one() -> None:
    rng = random.Random(12)
    for _ in range(300):
        nvars = rng.randint(1, 12)
        rels: dict[str, _Relation] = {}
        for name in "abcd":
            rel = _Relation()
            for _ in range(rng.randint(0, 4)):
                rel.add((rng.randint(0, 3),))
            rels[name] = rel
        lits = [
            _Literal(rng.choice("abcde"), tuple(
                ("c", rng.randint(0, 3)) if rng.random() < 0.2 else ("v", rng.randrange(nvars))
                for _ in range(rng.randint(0, 3))
            ))
            for _ in range(rng.choice((rng.randint(0, 7), rng.randint(25, 60))))
        ]
        bound = [rng.random() < 0.3 for _ in range(nvars)]
        got = [lits.index(lit) if lits.count(lit) == 1 else None for lit, _, _ in
               _join_order(lits, rels, list(bound), Limits())]
        ref = _reference_order(lits, rels, bound)
        assert all(g is None or g == r for g, r in zip(got, ref, strict=True))


def test_a_timeout_during_grounding_is_a_status() -> None:
    d, p = subtasks_domain(8_000)
    r = plan(d, p, timeout=0)
    assert r.status is PlanStatus.TIMEOUT and "grounding" in r.message


# ------------------------------------------------------------------ memory in every phase


def test_memory_is_checked_while_grounding(monkeypatch: pytest.MonkeyPatch) -> None:
    readings = itertools.count(100)
    monkeypatch.setattr(limits_mod, "resident_mb", lambda: float(next(readings)))
    d, p = wide_action(8, 30)
    r = plan(d, p, timeout=None, memory_mb=150)
    assert r.status is PlanStatus.MEMOUT and "while grounding" in r.message


def _in(frame: FrameType | None, part: str) -> bool:
    while frame is not None:
        if part in frame.f_code.co_filename.replace("\\", "/"):
            return True
        frame = frame.f_back
    return False


@pytest.mark.parametrize(
    ("phase", "where"),
    [("grounding", "planner/grounding/"), ("searching", "planner/search.py")],
)
def test_memory_is_checked_in_every_phase(monkeypatch: pytest.MonkeyPatch, phase: str,
                                          where: str) -> None:
    """Memory that grows only while grounding, or only while searching, stops that phase."""
    def reading() -> float:
        return 1_000.0 if _in(sys._getframe(1), where) else 100.0

    monkeypatch.setattr(limits_mod, "resident_mb", reading)
    d = hddl.parse_domain(FIX / "infinite-po-domain.hddl")
    p = hddl.parse_problem(FIX / "infinite-po.hddl")
    r = plan(d, p, timeout=None, memory_mb=150, max_nodes=100_000)
    assert r.status is PlanStatus.MEMOUT and r.message.endswith(f"exceeded while {phase}")
    assert (r.stats.nodes_expanded > 0) is (phase == "searching")


def test_memory_is_checked_after_parsing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Inputs given as paths are parsed inside ``plan``: what parsing adds is charged to the run
    (on files this small the parser's reports are not yet due: the budget is seen when it
    returns; ``tests/test_limits_phases.py`` stops it inside its loops)."""
    readings = iter([100.0])
    monkeypatch.setattr(limits_mod, "resident_mb", lambda: next(readings, 1_000.0))
    for insertion in (False, True):
        readings = iter([100.0])
        r = plan(FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl", timeout=None,
                 memory_mb=150, insertion=insertion)
        assert r.status is PlanStatus.MEMOUT
        assert r.message == "memory limit of 150 MiB exceeded while parsing"


def test_a_deadline_passed_while_parsing_is_a_timeout() -> None:
    r = plan(FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl", timeout=0)
    assert r.status is PlanStatus.TIMEOUT and r.message == "timeout while parsing"


def test_the_budget_is_on_top_of_the_memory_in_use() -> None:
    """``memory_mb`` is what the run may add: memory the caller holds is not charged."""
    lim = Limits(memory_mb=50)
    held = bytearray(80 * 2**20)  # more than the budget, touched so it is resident
    held[:: 4096] = b"x" * len(held[:: 4096])
    assert lim.memory_used() >= 70
    with pytest.raises(Stop):
        lim.check_memory()
    fresh = Limits(memory_mb=50)
    fresh.check_memory()  # the same memory, held before this run started: no MEMOUT
    assert fresh.memory_used() < 10
    del held


def peak_mb() -> float:
    """The peak resident size (``VmHWM``) since the last reset through ``/proc/self/clear_refs``."""
    with open("/proc/self/status", encoding="ascii") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmHWM:"))


def _child(body: str) -> list[str]:
    """Run ``body`` in a fresh interpreter (its memory figures are its own); its stdout words."""
    script = f"import sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\n" + textwrap.dedent(body)
    # a guard against a hang only: the verdicts depend on memory, not on time
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=1_800, check=True).stdout.split()


@pytest.mark.parametrize(
    ("phase", "setup", "budget"),
    [
        # an 8-parameter action over 30 objects: it used to grow to gigabytes and end in TIMEOUT
        ("grounding", "d, p = wide_action(8, 30); kw = {}", 150),
        # an infinite partial-order space: the open list grows with every node
        ("searching", "d = hddl.parse_domain(FIX / 'infinite-po-domain.hddl');"
         " p = hddl.parse_problem(FIX / 'infinite-po.hddl'); kw = {'search': 'gbfs'}", 20),
    ],
)
def test_memory_limit_holds_for_real(phase: str, setup: str, budget: int) -> None:
    """A real run into its memory budget: MEMOUT in that phase, the growth within 10 % of the
    budget (deterministic: no deadline, so the same allocations every time)."""
    if not Path("/proc/self/clear_refs").exists():
        pytest.skip("needs Linux's /proc/self/clear_refs to measure the peak of one call")
    out = _child(
        f"""
        import hddl
        from test_limits import FIX, wide_action, peak_mb
        from hddl.planner import plan
        from hddl.planner.limits import resident_mb
        {setup}
        base = resident_mb()
        # the peak from here on (building the parser and importing peaks higher than it stays)
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        r = plan(d, p, timeout=None, memory_mb={budget}, **kw)
        print(r.status.value, r.message.endswith("while {phase}"), round((peak_mb() - base) / {budget}, 3))
        """
    )
    assert out[:2] == ["memout", "True"]
    # it did reach the budget (the two readings differ by a page or so), and not far past it
    assert 0.95 <= float(out[2]) <= 1.10


def test_reading_gets_finer_near_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every 256 expansions far from the budget, every 16 past three quarters of it."""
    used = [0.0]
    reads: list[int] = []
    lim = Limits(memory_mb=100)

    def reading() -> float:
        reads.append(lim.expanded)
        return lim.memory_base + used[0]

    monkeypatch.setattr(limits_mod, "resident_mb", reading)
    for _ in range(1_024):
        lim.tick()
    assert reads == [256, 512, 768, 1_024]
    used[0] = 80.0
    reads.clear()
    for _ in range(1_024):
        lim.tick()
    # read at 1,280 (past three quarters), then every 16 up to 2,048
    assert reads[:3] == [1_280, 1_296, 1_312] and len(reads) == 49
    used[0] = 101.0
    with pytest.raises(Stop):
        for _ in range(16):
            lim.tick()


def test_cli_memory_limit_is_the_process_ceiling(tmp_path: Path) -> None:
    """``hddl plan --memory-mb N`` bounds the process (the files parsed by then included): its
    peak ends within 10 % of N, and the message names N."""
    d, p = wide_action(8, 30)
    (tmp_path / "d.hddl").write_text(hddl.dumps(d))
    (tmp_path / "p.hddl").write_text(hddl.dumps(p))
    out = _child(
        f"""
        import contextlib, io, json
        from hddl.cli import main
        from test_limits import peak_mb
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(["plan", {str(tmp_path / "d.hddl")!r}, {str(tmp_path / "p.hddl")!r},
                         "--memory-mb", "250", "--timeout", "3600", "--format", "json"])
        doc = json.loads(buf.getvalue())
        # VmHWM: this process's own peak (getrusage's would include the RSS of the process
        # it was forked from, a big test worker)
        print(code, doc["status"], round(peak_mb() / 250, 3), doc["message"].replace(" ", "_"))
        """
    )
    assert out[:2] == ["1", "memout"]
    assert 0.95 <= float(out[2]) <= 1.10
    assert out[3] == "the_process's_memory_limit_of_250_MiB_was_exceeded_while_grounding"


def test_no_false_memout_after_a_large_problem() -> None:
    """A worker that plans one problem after another (an evaluation's, a benchmark's): after a
    large problem grew it by 300 MiB, a small one with a budget of 150 MiB is solved — with the
    resident-size reading and with the peak reading of a platform without ``/proc`` (the peak
    stays at the large problem's high-water mark; compared with the budget as such, every later
    problem was a MEMOUT)."""
    out = _child(
        """
        from test_limits import wide_action
        import hddl
        from hddl.planner import limits, plan
        big, small = wide_action(8, 30), wide_action(2, 3)
        print(plan(*big, timeout=None, memory_mb=300).status.value)
        print(plan(*small, timeout=None, memory_mb=150).status.value)
        # no /proc, no psutil: the peak from getrusage is all there is
        limits.resident_mb = limits._peak_rss_mb
        print(plan(*small, timeout=None, memory_mb=150).status.value)
        """
    )
    assert out == ["memout", "solved", "solved"]


# ------------------------------------------------------------------ node budgets


def test_node_budget_is_a_status_and_exact() -> None:
    d = hddl.parse_domain(FIX / "infinite-po-domain.hddl")
    p = hddl.parse_problem(FIX / "infinite-po.hddl")
    r = plan(d, p, timeout=None, max_nodes=2_000)
    assert r.status is PlanStatus.NODE_LIMIT and "2000 expansions" in r.message
    assert r.stats.nodes_expanded == 2_001


@pytest.mark.parametrize("name", ["features", "infinite", "wrapper-unsolvable"])
def test_without_a_deadline_a_run_is_the_same_every_time(name: str) -> None:
    dom = "wrapper" if name.startswith("wrapper") else name
    d = hddl.parse_domain(FIX / f"{dom}-domain.hddl")
    p = hddl.parse_problem(FIX / f"{name}.hddl")
    one = plan(d, p, timeout=None, max_nodes=200_000)
    two = plan(d, p, timeout=None, max_nodes=200_000)
    assert one.status is two.status and one.status in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE)
    assert (one.stats.nodes_expanded, one.stats.search) == (two.stats.nodes_expanded, two.stats.search)
    assert one.plan == two.plan


def test_cli_node_budget(capsys: pytest.CaptureFixture[str]) -> None:
    from hddl.cli import main

    d, p = FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl"
    assert main(["plan", str(d), str(p), "--timeout", "0", "--max-nodes", "300", "--format", "json"]) == 1
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "node-limit" and doc["stats"]["nodes_expanded"] == 301
