"""The clock a planner deadline counts (``Limits.clock``, ``hddl.plan(clock=)``,
``hddl plan --clock``): wall time by default, or the process's CPU time, which does not run
while the process sleeps or waits for a core.  No verdict here depends on the machine's speed:
deadlines are read from fake clocks that advance per reading, and the one real CPU clock case
compares a sleep (which always advances wall time) with a CPU budget far above what reading the
clock costs."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pytest

import hddl
from hddl.planner import PlanStatus, command, plan
from hddl.planner import limits as limits_mod
from hddl.planner.limits import CLOCK_MASK, Limits, Stop, clock_named

FIX = Path(__file__).parent / "fixtures" / "planner"


class FakeClock:
    """A clock that advances ``step`` seconds at every reading, and counts the readings."""

    def __init__(self, step: float = 1.0) -> None:
        self.now = 0.0
        self.step = step
        self.readings = 0

    def __call__(self) -> float:
        self.readings += 1
        self.now += self.step
        return self.now


def test_clock_names() -> None:
    assert clock_named("wall") is time.monotonic
    assert clock_named("cpu") is time.process_time
    with pytest.raises(ValueError, match="unknown clock 'gpu' \\(one of wall, cpu\\)"):
        clock_named("gpu")
    assert Limits().clock is time.monotonic  # the default is unchanged


def test_step_and_tick_read_the_given_clock() -> None:
    fake = FakeClock(step=0.0)
    lim = Limits(deadline=10.0, clock=fake)
    for _ in range(CLOCK_MASK + 1):
        lim.step()
    assert fake.readings == 1  # once every 256 steps
    fake.now = 11.0
    with pytest.raises(Stop) as stop:
        for _ in range(CLOCK_MASK + 1):
            lim.tick()
    assert stop.value.outcome == "timeout"
    assert lim.stopped() == "timeout"
    fake.now = 0.0
    assert lim.stopped() is None


def test_cpu_clock_does_not_advance_while_sleeping() -> None:
    # the same budget on both clocks; a sleep passes it on the wall clock whatever the machine,
    # while the CPU time the sleep uses is microseconds, far below the budget on any machine
    budget, nap = 0.25, 0.5
    wall = Limits(deadline=time.monotonic() + budget)
    cpu = Limits(deadline=time.process_time() + budget, clock=time.process_time)
    time.sleep(nap)
    assert wall.stopped() == "timeout"
    assert cpu.stopped() is None


def test_plan_deadline_in_the_chosen_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    # an infinite partial-order space: only the deadline ends the search; the fake CPU clock
    # passes 20 s after 20 readings, so the run stops after a few thousand expansions whatever
    # the machine, which shows that every phase (grounding, the portfolio, the searches) reads
    # the run's clock and not the wall clock
    fake = FakeClock()
    monkeypatch.setitem(limits_mod.CLOCKS, "cpu", fake)
    r = plan(FIX / "infinite-po-domain.hddl", FIX / "infinite-po.hddl", timeout=20, clock="cpu")
    assert r.status is PlanStatus.TIMEOUT
    assert r.message == "no plan found within 20 s of CPU time"
    assert fake.readings >= 20
    assert r.stats.nodes_expanded >= CLOCK_MASK  # the search ran until the fake deadline


def test_plan_clock_cpu_solves_and_bad_clock_is_an_error() -> None:
    d, p = hddl.parse_domain(FIX / "po-domain.hddl"), hddl.parse_problem(FIX / "po.hddl")
    r = hddl.plan(d, p, timeout=600, clock="cpu")
    assert r.status is PlanStatus.SOLVED and r.plan is not None and hddl.verify(d, p, r.plan).ok
    bad = hddl.plan(d, p, clock="sundial")
    assert bad.status is PlanStatus.ERROR
    assert bad.message == "unknown clock 'sundial' (one of wall, cpu)"
    bad = hddl.plan(d, p, clock="sundial", insertion=True)
    assert bad.status is PlanStatus.ERROR and "unknown clock 'sundial'" in bad.message


def test_insertion_deadline_in_the_chosen_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeClock()
    monkeypatch.setitem(limits_mod.CLOCKS, "cpu", fake)
    # the fake clock passes the deadline at its second reading: grounding stops at once
    r = hddl.plan(FIX / "po-domain.hddl", FIX / "po.hddl", timeout=0.5, clock="cpu",
                  insertion=True)
    assert r.status is PlanStatus.TIMEOUT and fake.readings >= 2


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    parser = argparse.ArgumentParser(prog="hddl plan")
    command.add_arguments(parser)
    code = command.run(parser.parse_args(list(argv)))
    return code, capsys.readouterr().err


def test_cli_clock(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    dom, prob = str(FIX / "po-domain.hddl"), str(FIX / "po.hddl")
    code, err = _cli(capsys, dom, prob, "--clock", "cpu", "--timeout", "600")
    assert code == 0 and err.startswith("solved")
    fake = FakeClock()
    monkeypatch.setitem(limits_mod.CLOCKS, "cpu", fake)
    code, err = _cli(capsys, str(FIX / "infinite-po-domain.hddl"), str(FIX / "infinite-po.hddl"),
                     "--clock", "cpu", "--timeout", "20")
    assert code == 1 and err.startswith("timeout: no plan found within 20 s of CPU time")
    code, err = _cli(capsys, dom, prob, "--clock", "cpu", "--planner", "panda")
    assert code == 2 and "--clock cpu is for the embedded planner" in err
    with pytest.raises(SystemExit):
        _cli(capsys, dom, prob, "--clock", "sundial")
