"""The Dask executor: units of work as tasks of a ``distributed`` cluster.

Without a scheduler address or client, a ``LocalCluster`` of worker processes (one thread each)
is started on loopback for the run and shut down after it.  With ``scheduler="tcp://HOST:PORT"``
(a cluster started by ``dask scheduler`` / ``dask worker``, dask-jobqueue on SLURM, ...) or a
``client``, the units go to that cluster.

The guarantees of :mod:`vision2htn.executors` hold here too:

- *hard limit*: the client watches which units the scheduler reports as processing; a unit
  still running past its limit is cancelled and its worker restarted (the nanny starts a fresh
  process), so a stuck planner does not hold a worker;
- *a lost worker*: the scheduler reruns a unit whose worker died; a cluster this executor
  starts allows one such rerun (``distributed.scheduler.allowed-failures = 1``), after which
  the unit is reported LOST with the scheduler's reason.  On a cluster of your own, its
  scheduler's setting decides (Dask's default allows three reruns);
- results come back to the calling thread; nothing runs twice once reported;
- a unit is given to a worker only when one of its threads is idle (the client dispatches;
  the cluster holds no queue of ours), so it runs at once and its clock is its running time,
  and a worker that dies or is restarted takes only the units it was running with it.  Give
  the workers of a cluster of your own one thread each (``dask worker SCHEDULER --nthreads 1``):
  a restart for an overdue unit takes the other units of that worker along (they are rerun).

Progress shows in the cluster's dashboard (task prefix ``vision2htn-unit``); :meth:`describe`
names its address.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any

from . import Executor, ExecutorError, OnOutcome, Outcome, OutcomeKind, Unit

__all__ = ["DaskExecutor"]

#: seconds between two looks at what the scheduler is processing (for the hard limit)
POLL = 0.5


def _check_address(address: str) -> str:
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address if "://" in address else f"tcp://{address}")
    except ValueError as exc:
        raise ExecutorError(f"not a scheduler address: {address!r} ({exc}; expected "
                            "tcp://HOST:PORT)") from None
    if parts.scheme not in ("tcp", "tls", "ws", "wss", "inproc", "ucx") or not parts.hostname:
        raise ExecutorError(f"not a scheduler address: {address!r} (expected tcp://HOST:PORT)")
    try:
        port = parts.port
    except ValueError:
        port = None
    if port is None and parts.scheme != "inproc":
        raise ExecutorError(f"the scheduler address {address!r} has no valid port "
                            "(expected tcp://HOST:PORT)")
    return address if "://" in address else f"tcp://{address}"


class DaskExecutor(Executor):
    """Units as tasks on a Dask cluster (``workers`` processes of a ``LocalCluster`` when no
    ``scheduler`` address or ``client`` is given)."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 client: Any = None) -> None:
        try:
            import dask
            import distributed
        except ImportError as exc:
            raise ExecutorError(f"the dask executor needs {exc.name}: install it with "
                                'python -m pip install "vision2htn[dask]"') from None
        self._cluster: Any = None
        self._own_client = False
        if client is not None:
            self.client = client
        elif scheduler is not None:
            address = _check_address(scheduler)
            try:
                self.client = distributed.Client(address, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise ExecutorError(f"cannot reach the Dask scheduler at {address}: "
                                    f"{exc}") from None
            self._own_client = True
        else:
            n = workers or os.cpu_count() or 1
            if n < 1:
                raise ExecutorError(f"workers must be at least 1 (got {n})")
            with dask.config.set({
                # one rerun of a unit whose worker died, as the local executor does
                "distributed.scheduler.allowed-failures": 1,
                # a worker holds only the unit it runs, so "processing" means "running"
                "distributed.scheduler.worker-saturation": 1.0,
            }):
                self._cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
                self.client = distributed.Client(self._cluster)
                self.client.wait_for_workers(n, timeout=120)
            self._own_client = True

    def describe(self) -> str:
        try:
            n = len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
        except Exception:
            n = 0
        where = "LocalCluster" if self._cluster is not None else "cluster"
        link = getattr(self.client, "dashboard_link", None)
        return (f"dask: {where} of {n} worker(s) at {self.client.scheduler.address}"
                + (f", dashboard {link}" if link else ""))

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def _running(self) -> dict[str, str]:
        """key -> worker address of the units the scheduler reports as processing."""
        try:
            processing = self.client.processing()
        except Exception:
            return {}
        return {str(k): w for w, keys in processing.items() for k in keys}

    def _free_slots(self, running: dict[str, str], assigned: dict[str, str]) -> list[str]:
        """One entry per idle thread of the cluster (a worker's address, as often as it has
        idle threads), counting what it processes and what was just given to it."""
        try:
            workers = self.client.scheduler_info(n_workers=-1).get("workers", {})
        except Exception:
            return []
        busy: dict[str, int] = {}
        for w in running.values():
            busy[w] = busy.get(w, 0) + 1
        for key, w in assigned.items():
            if key not in running:
                busy[w] = busy.get(w, 0) + 1
        slots: list[str] = []
        for addr in sorted(workers):
            slots += [addr] * max(0, int(workers[addr].get("nthreads", 1)) - busy.get(addr, 0))
        return slots

    def run(self, fn: Callable[[Any], Any], units: Sequence[Unit[Any]],
            on_outcome: OnOutcome) -> None:
        if not units:
            return
        from distributed import KilledWorker
        from distributed import wait as dask_wait

        token = uuid.uuid4().hex[:12]
        pending = list(units)
        futures: dict[Any, Unit[Any]] = {}
        #: key -> the worker it was given to / where it was last seen, and since when
        assigned: dict[str, str] = {}
        since: dict[str, float] = {}
        try:
            while pending or futures:
                now = time.monotonic()
                running = self._running()
                # no more units out than idle threads, so that a unit runs as soon as it is
                # given out and a worker's death or restart concerns the unit it runs, not
                # queued ones (Dask gives a task to the least occupied worker: an idle one)
                for addr in self._free_slots(running, assigned) if pending else []:
                    u = pending.pop(0)
                    fut = self.client.submit(
                        fn, u.payload, key=f"vision2htn-unit-{token}-{u.index}", pure=False,
                        retries=0)
                    futures[fut] = u
                    assigned[fut.key] = addr
                    since[fut.key] = now
                    if not pending:
                        break
                with contextlib.suppress(TimeoutError):
                    dask_wait(list(futures), timeout=POLL, return_when="FIRST_COMPLETED")
                now = time.monotonic()
                running = self._running()
                for key, w in running.items():
                    if key in assigned and assigned[key] != w:
                        # rerun elsewhere after its worker died: its clock starts again
                        assigned[key], since[key] = w, now
                for fut in sorted((f for f in futures if f.done()),
                                  key=lambda f: futures[f].index):
                    u = futures.pop(fut)
                    assigned.pop(fut.key, None)
                    seconds = now - since.pop(fut.key, now)
                    status = fut.status
                    value = fut.result() if status == "finished" else None
                    exc = fut.exception() if status == "error" else None
                    # forget the key at once: while the client holds it, the scheduler
                    # recomputes a reported unit whose result sat on a worker that died
                    # later, and that rerun takes a worker slot from the units still due
                    fut.release()
                    if status == "finished":
                        on_outcome(u, Outcome(OutcomeKind.DONE, value=value, seconds=seconds))
                        continue
                    if isinstance(exc, KilledWorker):
                        on_outcome(u, Outcome(OutcomeKind.LOST, message=(
                            "the worker process died while running it, also on the rerun "
                            f"(Dask: {exc})")))
                    else:
                        on_outcome(u, Outcome(OutcomeKind.FAILED, message=(
                            f"{type(exc).__name__}: {exc}" if exc is not None
                            else f"the task ended as {status}")))
                overdue = [f for f in futures if now - since[f.key] > futures[f].limit]
                for fut in overdue:
                    u = futures.pop(fut)
                    worker = running.get(fut.key, assigned[fut.key])
                    seconds = now - since.pop(fut.key)
                    assigned.pop(fut.key)
                    fut.cancel(force=True)
                    try:  # the planner thread cannot be stopped: the worker process goes
                        self.client.restart_workers([worker], timeout=60)
                    except Exception:
                        logging.getLogger(__name__).warning(
                            "could not restart worker %s after an overdue unit", worker)
                    on_outcome(u, Outcome(OutcomeKind.OVERDUE, seconds=seconds,
                                          message=f"stopped after {seconds:.0f} s"))
        finally:
            if futures:
                self.client.cancel(list(futures), force=True)
