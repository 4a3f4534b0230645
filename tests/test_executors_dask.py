"""The Dask executor never waits on a cluster that cannot run anything.

Dask's ``LocalCluster`` closes for good the nanny of a worker that is away when its lost-worker
timeout (15 s) after an earlier loss of that worker expires — also while the nanny is
restarting that worker, which is what a loaded machine does after a kill: the cluster then has
no worker and nobody starts one.  The executor's cluster leaves a restarting nanny alone, and
the executor starts closed ones again; these tests apply Dask's rule with a timeout of 0 s, so
that the nanny is closed at every loss.  Verdicts do not depend on speed: a unit's hard limit and
a thread's join only keep a broken executor from hanging the suite.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from vision2htn.executors import Executor, Outcome, OutcomeKind, Unit

pytest.importorskip("distributed", reason="the dask extra is not installed")

import dask  # after the skip: the extra is optional
import distributed

from vision2htn.executors.dask import DaskExecutor, _local_cluster_class

FIX = Path(__file__).parent / "fixtures" / "evaluate"
#: a unit's hard limit and the thread's join: far above what a loaded machine needs
GUARD = 300.0


@pytest.fixture(scope="module")
def workers_module() -> Iterator[Any]:
    mp = pytest.MonkeyPatch()
    mp.syspath_prepend(str(FIX))
    import workers

    yield workers
    mp.undo()


@pytest.fixture(scope="module")
def one_worker(workers_module: Any) -> Iterator[DaskExecutor]:
    ex = DaskExecutor(workers=1)
    yield ex
    ex.close()


@pytest.fixture
def lost_at_once(one_worker: DaskExecutor, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The cluster closes the nanny of a lost worker at once, before it can restart the worker
    (Dask's rule; the executor's cluster would leave a restarting nanny alone)."""
    cls = _local_cluster_class()
    monkeypatch.setattr(cls, "_starts_its_worker", staticmethod(lambda nanny: False))
    with dask.config.set({"distributed.deploy.lost-worker-timeout": "0s"}):
        yield


def _run_guarded(ex: Executor, fn: Any, units: list[Unit[Any]]) -> dict[int, Outcome[Any]]:
    """Every unit reported exactly once, within the guard (else the executor hung)."""
    got: dict[int, Outcome[Any]] = {}
    errors: list[BaseException] = []

    def on(u: Unit[Any], o: Outcome[Any]) -> None:
        assert u.index not in got  # exactly once
        got[u.index] = o

    def target() -> None:
        try:
            ex.run(fn, units, on)
        except BaseException as exc:
            errors.append(exc)

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(GUARD)
    assert not t.is_alive(), f"the executor hung; reported so far: {got}"
    assert not errors, errors
    assert sorted(got) == sorted(u.index for u in units)
    return got


def _kill_the_victim(folder: Path) -> threading.Thread:
    def killer() -> None:
        pid_file = folder / "pid"
        for _ in range(6000):  # a step budget, not a verdict: the victim waits 120 s for us
            if pid_file.exists():
                os.kill(int(pid_file.read_text()), signal.SIGKILL)
                return
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    return t


def _victim_and_ok(folder: Path) -> list[Unit[Any]]:
    return [Unit(0, ("victim", str(folder)), GUARD), Unit(1, ("ok", str(folder)), GUARD)]


def _victim_ran_twice(folder: Path) -> bool:
    runs = sorted(folder.glob("runs-victim-*"))
    return len(runs) == 2 and runs[0].read_text() != runs[1].read_text()


def test_a_worker_whose_nanny_dask_closed_is_started_again(
        one_worker: DaskExecutor, workers_module: Any, lost_at_once: None,
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    # the only worker is killed and Dask closes its nanny: before the fix the victim waited
    # for its hard limit and the other unit for ever
    killer = _kill_the_victim(tmp_path)
    with caplog.at_level(logging.WARNING, logger="vision2htn.executors.dask"):
        got = _run_guarded(one_worker, workers_module.unit, _victim_and_ok(tmp_path))
    killer.join()
    assert got[0].kind is OutcomeKind.DONE and str(got[0].value).startswith("victim in")
    assert got[1].kind is OutcomeKind.DONE
    assert _victim_ran_twice(tmp_path)
    assert "runs 0 of its 1 worker(s)" in caplog.text  # the reason is logged
    assert one_worker._cluster is not None and len(one_worker._cluster.workers) == 1


def test_a_cluster_that_gets_no_worker_back_is_started_anew(
        one_worker: DaskExecutor, workers_module: Any, lost_at_once: None,
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cluster = one_worker._cluster
    assert cluster is not None
    # replacements never come: the closed nanny is not started again
    monkeypatch.setattr(one_worker, "_reopen_closed_workers", lambda now: None)
    monkeypatch.setattr(one_worker, "no_worker_timeout", 1.0)
    killer = _kill_the_victim(tmp_path)
    got = _run_guarded(one_worker, workers_module.unit, _victim_and_ok(tmp_path))
    killer.join()
    assert got[0].kind is OutcomeKind.DONE and got[1].kind is OutcomeKind.DONE
    assert _victim_ran_twice(tmp_path)
    assert one_worker._cluster is not None and one_worker._cluster is not cluster
    assert cluster.status.name == "closed"  # the old one was shut down


def test_units_are_lost_with_the_reason_when_no_cluster_can_be_started(
        one_worker: DaskExecutor, workers_module: Any, lost_at_once: None,
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cluster = one_worker._cluster
    assert cluster is not None
    monkeypatch.setattr(one_worker, "_reopen_closed_workers", lambda now: None)
    monkeypatch.setattr(one_worker, "no_worker_timeout", 1.0)

    def cannot_start() -> None:
        raise OSError("no ports left")

    monkeypatch.setattr(one_worker, "_start_cluster", cannot_start)
    killer = _kill_the_victim(tmp_path)
    got = _run_guarded(one_worker, workers_module.unit, _victim_and_ok(tmp_path))
    killer.join()
    # the running unit and the one never given out, both with the reason
    for o in got.values():
        assert o.kind is OutcomeKind.LOST
        assert "no live worker" in o.message and "OSError: no ports left" in o.message
    # the next run tries again: still impossible, every unit is reported at once
    got = _run_guarded(one_worker, workers_module.unit, [Unit(0, ("ok", str(tmp_path)), GUARD)])
    assert got[0].kind is OutcomeKind.LOST and "could not be started" in got[0].message
    # and once a cluster can start, the executor works again
    monkeypatch.undo()
    got = _run_guarded(one_worker, workers_module.unit, [Unit(0, ("ok", str(tmp_path)), GUARD)])
    assert got[0].kind is OutcomeKind.DONE
    assert one_worker._cluster is not None and len(one_worker._cluster.workers) == 1


def test_a_cluster_of_your_own_without_workers_is_reported_after_the_bound(
        workers_module: Any, tmp_path: Path) -> None:
    # a scheduler nobody gives workers to (in this process: no worker process is started)
    with distributed.LocalCluster(n_workers=0, processes=False,  # in-process: inproc://
                                  dashboard_address="127.0.0.1:0") as c, \
            distributed.Client(c) as client:
        assert DaskExecutor(client=client).no_worker_timeout is None  # by default: it waits
        ex = DaskExecutor(client=client, no_worker_timeout=1.0)
        units = [Unit(i, ("ok", str(tmp_path)), GUARD) for i in range(3)]
        got = _run_guarded(ex, workers_module.unit, units)
        for o in got.values():
            assert o.kind is OutcomeKind.LOST and "no live worker" in o.message
            assert "raise no_worker_timeout" in o.message
        assert not list(tmp_path.glob("runs-*"))  # nothing ran


def test_a_result_that_cannot_be_fetched_is_waited_for_not_lost(
        one_worker: DaskExecutor, workers_module: Any, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the first fetch of a result times out (its worker died after finishing the unit): the
    # unit stays due and is reported once, when its result comes
    real = distributed.Future.result
    calls: list[float | None] = []

    def flaky(self: Any, timeout: float | None = None) -> Any:
        calls.append(timeout)
        if len(calls) == 1:
            raise TimeoutError("the worker holding it is gone")
        return real(self, timeout=timeout)

    monkeypatch.setattr(distributed.Future, "result", flaky)
    got = _run_guarded(one_worker, workers_module.unit, [Unit(0, ("ok", str(tmp_path)), GUARD)])
    assert got[0].kind is OutcomeKind.DONE and str(got[0].value).startswith("ok in")
    assert len(calls) >= 2 and all(t is not None for t in calls)  # every fetch is bounded


def test_the_cluster_closes_only_a_nanny_that_does_not_restart_its_worker(
        one_worker: DaskExecutor) -> None:
    cluster = one_worker._cluster
    assert cluster is not None and isinstance(cluster, distributed.LocalCluster)
    nanny = next(iter(cluster.workers.values()))
    assert type(cluster)._starts_its_worker(nanny)  # up, with its worker process

    from distributed.core import Status

    class Closed:
        status = Status.closed

        def is_alive(self) -> bool:
            return False

    assert not type(cluster)._starts_its_worker(Closed())
