"""The Dask executor: units of work as tasks of a ``distributed`` cluster.

Without a scheduler address or client, a ``LocalCluster`` of worker processes (one thread each)
is started on loopback for the run and shut down after it.  With ``scheduler="tcp://HOST:PORT"``
(a cluster started by ``dask scheduler`` / ``dask worker``, dask-jobqueue on SLURM, ...) or a
``client``, the units go to that cluster.

The guarantees of :mod:`vision2htn.executors` hold here too:

- *hard limit*: the client watches which units the scheduler reports as processing; a unit
  still running past its limit is cancelled and its worker restarted (the nanny starts a fresh
  process), so a stuck planner does not hold a worker.  The clock runs only while the unit runs:
  a unit whose worker died waits for another one with its clock held at zero;
- *a lost worker*: the scheduler reruns a unit whose worker died; a cluster this executor
  starts allows one such rerun (``distributed.scheduler.allowed-failures = 1``), after which
  the unit is reported LOST with the scheduler's reason.  On a cluster of your own, its
  scheduler's setting decides (Dask's default allows three reruns);
- *a cluster without workers*: Dask's ``LocalCluster`` closes for good the nanny of a worker
  that is away when its lost-worker timeout (``distributed.deploy.lost-worker-timeout``, 15 s)
  after an earlier loss of that worker expires — also while the nanny is restarting it, which
  is common when workers are killed (an overdue unit, a crash) on a loaded machine.  The
  cluster started here closes only a nanny that does not restart its worker, and the executor
  starts closed workers again (``cluster.scale``).  When the cluster has had no live worker for
  ``no_worker_timeout`` seconds (120 s by default for a ``LocalCluster``), the ``LocalCluster``
  is started anew once per run and the units it held are given out again; if that fails too,
  the units not yet reported are reported LOST with the reason.  On a cluster of your own the
  executor waits for workers (it logs a warning) unless ``no_worker_timeout`` is given;
- results come back to the calling thread; nothing runs twice once reported;
- a unit is given to a worker only when one of its threads is idle (the client dispatches;
  the cluster holds no queue of ours), so it runs at once and its clock is its running time,
  and a worker that dies or is restarted takes only the units it was running with it.  Give
  the workers of a cluster of your own one thread each (``dask worker SCHEDULER --nthreads 1``):
  a restart for an overdue unit takes the other units of that worker along (they are rerun).

Every call to the cluster that can block is bounded (a worker restart by
:data:`RESTART_TIMEOUT`, fetching a result by :data:`FETCH_TIMEOUT`, closing a cluster by
:data:`CLOSE_TIMEOUT`).  Progress shows in the
cluster's dashboard (task prefix ``vision2htn-unit``); :meth:`describe` names its address.
Dask's own log messages are silenced below ``log_level`` (``logging.ERROR``); pass
``log_level=logging.INFO`` to see the scheduler's and the nannies' messages.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any, Literal

from . import Executor, ExecutorError, OnOutcome, Outcome, OutcomeKind, Unit

__all__ = ["DaskExecutor"]

log = logging.getLogger(__name__)

#: seconds between two looks at what the scheduler is processing (for the hard limit)
POLL = 0.5
#: seconds a LocalCluster may have no live worker before it is started anew (then: LOST)
NO_WORKER_TIMEOUT = 120.0
#: seconds to wait for the restart of an overdue unit's worker (it goes on in the background)
RESTART_TIMEOUT = 20.0
#: seconds to wait for a finished unit's result to come from its worker
FETCH_TIMEOUT = 10.0
#: seconds to wait for a cluster or client to close
CLOSE_TIMEOUT = 20.0
#: seconds to wait for the workers of a new LocalCluster
START_TIMEOUT = 120.0
#: seconds between two attempts to start the closed workers of a LocalCluster again
REOPEN_EVERY = 5.0
#: seconds without a live worker before a warning is logged
WARN_AFTER = 10.0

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


_CLUSTER_CLASS: Any = None


def _local_cluster_class() -> Any:
    """``distributed.LocalCluster``, except that the nanny of a lost worker is closed only when
    it is not starting that worker again.

    Dask's ``SpecCluster`` closes the nanny of a worker that is away when the lost-worker
    timeout after its loss expires, also while the nanny is restarting it (often, on a loaded
    machine), and then starts none.  Here a running nanny with a live process is left to finish;
    a nanny that is closed or has no process is closed as Dask does (and the executor starts it
    again).  Should Dask rename the hook, its own rule applies and the executor still starts the
    closed workers again.
    """
    global _CLUSTER_CLASS
    if _CLUSTER_CLASS is not None:
        return _CLUSTER_CLASS
    import asyncio

    import dask
    import distributed
    from dask.utils import parse_timedelta
    from distributed.core import Status
    from distributed.deploy.cluster import Cluster

    class NannyKeepingLocalCluster(distributed.LocalCluster):  # type: ignore[misc]
        @staticmethod
        def _starts_its_worker(nanny: Any) -> bool:
            """The nanny is up and its worker process exists (it registers once started)."""
            return bool(nanny.status == Status.running and nanny.is_alive())

        def _update_worker_status(self, op: str, msg: Any) -> None:
            if op != "remove":
                super()._update_worker_status(op, msg)
                return
            name = self.scheduler_info["workers"][msg]["name"]

            def close_if_dead() -> None:
                nanny = self.workers.get(name)
                known = self.scheduler_info["workers"]
                if (nanny is None or msg in known
                        or any(d["name"] == name for d in known.values())
                        or self._starts_its_worker(nanny)):
                    return
                self._futures.add(asyncio.ensure_future(nanny.close()))
                del self.workers[name]

            delay = parse_timedelta(dask.config.get("distributed.deploy.lost-worker-timeout"))
            asyncio.get_running_loop().call_later(delay, close_if_dead)
            Cluster._update_worker_status(self, op, msg)

    _CLUSTER_CLASS = NannyKeepingLocalCluster
    return _CLUSTER_CLASS


class DaskExecutor(Executor):
    """Units as tasks on a Dask cluster (``workers`` processes of a ``LocalCluster`` when no
    ``scheduler`` address or ``client`` is given).

    ``no_worker_timeout``: seconds the cluster may have no live worker while units wait (then
    a ``LocalCluster`` is started anew, once per run, and units it cannot run are reported
    LOST); ``"auto"`` is :data:`NO_WORKER_TIMEOUT` for a ``LocalCluster`` and no bound (wait,
    with a warning) for a cluster of your own.  ``log_level``: Dask's messages below it are
    silenced (``LocalCluster`` only)."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 client: Any = None, *,
                 no_worker_timeout: float | Literal["auto"] | None = "auto",
                 log_level: int = logging.ERROR) -> None:
        try:
            import dask  # noqa: F401 - both parts of the extra are needed
            import distributed
        except ImportError as exc:
            raise ExecutorError(f"the dask executor needs {exc.name}: install it with "
                                'python -m pip install "vision2htn[dask]"') from None
        self._cluster: Any = None
        self._own_client = False
        #: workers the LocalCluster should have (None: a cluster of your own)
        self._wanted: int | None = None
        self._log_level = log_level
        self._last_reopen = -REOPEN_EVERY
        #: address -> since when it is being restarted (no unit is given to it meanwhile)
        self._restarting: dict[str, float] = {}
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
            self._wanted = n
            try:
                self._start_cluster()
            except Exception as exc:
                raise ExecutorError(f"could not start a Dask LocalCluster of {n} worker(s): "
                                    f"{type(exc).__name__}: {exc}") from None
            self._own_client = True
        if no_worker_timeout == "auto":
            no_worker_timeout = NO_WORKER_TIMEOUT if self._wanted is not None else None
        self.no_worker_timeout: float | None = no_worker_timeout

    def _start_cluster(self) -> None:
        """A LocalCluster of ``self._wanted`` one-thread workers and a client of it."""
        import dask
        import distributed

        assert self._wanted is not None
        with dask.config.set({
            # one rerun of a unit whose worker died, as the local executor does
            "distributed.scheduler.allowed-failures": 1,
            # a worker holds only the unit it runs, so "processing" means "running"
            "distributed.scheduler.worker-saturation": 1.0,
        }):
            cluster = _local_cluster_class()(
                n_workers=self._wanted, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address="127.0.0.1:0",
                silence_logs=self._log_level)
            try:
                client = distributed.Client(cluster)
                client.wait_for_workers(self._wanted, timeout=START_TIMEOUT)
            except BaseException:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=CLOSE_TIMEOUT)
                raise
        self._cluster, self.client = cluster, client
        self._restarting.clear()

    def _restart_cluster(self) -> str | None:
        """Close the LocalCluster and start a new one; the reason when that failed."""
        old_client, old_cluster = self.client, self._cluster
        self._cluster = None
        with contextlib.suppress(Exception):
            old_client.close(timeout=CLOSE_TIMEOUT)
        if old_cluster is not None:
            with contextlib.suppress(Exception):
                old_cluster.close(timeout=CLOSE_TIMEOUT)
        try:
            self._start_cluster()
        except Exception as exc:
            return f"{type(exc).__name__}: {exc}"
        return None

    def _address(self) -> str:
        try:
            return str(self.client.scheduler.address)
        except Exception:
            return "(no scheduler)"

    def describe(self) -> str:
        n = len(self._live_workers())
        where = "LocalCluster" if self._cluster is not None else "cluster"
        try:
            link = self.client.dashboard_link
        except Exception:
            link = None
        return (f"dask: {where} of {n} worker(s) at {self._address()}"
                + (f", dashboard {link}" if link else ""))

    def close(self) -> None:
        if self._own_client:
            with contextlib.suppress(Exception):
                self.client.close(timeout=CLOSE_TIMEOUT)
        if self._cluster is not None:
            self._cluster.close(timeout=CLOSE_TIMEOUT)
            self._cluster = None

    def _live_workers(self) -> dict[str, int]:
        """address -> threads of the workers the scheduler knows now (none when it cannot be
        asked)."""
        try:
            workers = self.client.scheduler_info(n_workers=-1).get("workers", {})
        except Exception:
            return {}
        return {str(a): int(w.get("nthreads", 1)) for a, w in workers.items()}

    def _running(self) -> dict[str, str] | None:
        """key -> worker address of the units the scheduler reports as processing (None when
        it cannot be asked)."""
        try:
            processing = self.client.processing()
        except Exception:
            return None
        return {str(k): w for w, keys in processing.items() for k in keys}

    def _free_slots(self, live: dict[str, int], running: dict[str, str],
                    assigned: dict[str, str], now: float) -> list[str]:
        """One entry per idle thread of the cluster (a worker's address, as often as it has
        idle threads), counting what it processes and what was just given to it; a worker
        being restarted has none."""
        for addr, t in list(self._restarting.items()):
            if addr not in live or now - t > 3 * RESTART_TIMEOUT:
                del self._restarting[addr]
        busy: dict[str, int] = {}
        for w in running.values():
            busy[w] = busy.get(w, 0) + 1
        #: units whose worker is gone: the scheduler gives them the next idle thread
        waiting = 0
        for key, w in assigned.items():
            if key not in running:
                if w in live:
                    busy[w] = busy.get(w, 0) + 1
                else:
                    waiting += 1
        slots: list[str] = []
        for addr in sorted(live):
            if addr not in self._restarting:
                slots += [addr] * max(0, live[addr] - busy.get(addr, 0))
        return slots[:max(0, len(slots) - waiting)]

    def _reopen_closed_workers(self, now: float) -> None:
        """Start again the workers the LocalCluster has closed (see the module docstring)."""
        cluster, wanted = self._cluster, self._wanted
        if cluster is None or wanted is None or now - self._last_reopen < REOPEN_EVERY:
            return
        try:
            have = len(cluster.workers)
        except Exception:
            return
        if have >= wanted:
            return
        self._last_reopen = now
        log.warning("the Dask LocalCluster runs %d of its %d worker(s) (the nanny of a lost "
                    "worker was closed when its lost-worker timeout expired); starting them "
                    "again", have, wanted)
        with contextlib.suppress(Exception):
            cluster.scale(wanted)

    def _restart_worker(self, worker: str, now: float) -> None:
        """Restart a worker (its planner thread cannot be stopped), for at most
        :data:`RESTART_TIMEOUT` seconds; it is given no unit until it is gone."""
        self._restarting[worker] = now
        try:
            self.client.restart_workers([worker], timeout=RESTART_TIMEOUT)
        except Exception as exc:
            log.warning("could not restart Dask worker %s after an overdue unit within %.0f s "
                        "(%s: %s); it gets no unit until it is gone", worker, RESTART_TIMEOUT,
                        type(exc).__name__, exc)

    def run(self, fn: Callable[[Any], Any], units: Sequence[Unit[Any]],
            on_outcome: OnOutcome) -> None:
        if not units:
            return
        from distributed import KilledWorker
        from distributed import wait as dask_wait

        token = uuid.uuid4().hex[:12]
        pending = list(units)
        futures: dict[Any, Unit[Any]] = {}
        #: key -> the worker it was given to / where it was last seen ("": none), and since
        #: when (its running time)
        assigned: dict[str, str] = {}
        since: dict[str, float] = {}
        #: since when the cluster has had no live worker
        idle_since: float | None = None
        warned = recreated = False

        def lose_all(reason: str) -> None:
            left = sorted([*futures.values(), *pending], key=lambda u: u.index)
            with contextlib.suppress(Exception):
                self.client.cancel(list(futures), force=True)
            futures.clear()
            pending.clear()
            for u in left:
                on_outcome(u, Outcome(OutcomeKind.LOST, message=reason))

        try:
            if self._wanted is not None and self._cluster is None:
                # the last run could not start a new LocalCluster: try once more
                problem = self._restart_cluster()
                if problem is not None:
                    lose_all(f"the Dask LocalCluster could not be started ({problem})")
                    return
            while pending or futures:
                now = time.monotonic()
                self._reopen_closed_workers(now)
                live = self._live_workers()
                if live:
                    if warned:
                        log.warning("the Dask cluster has %d live worker(s) again", len(live))
                    idle_since, warned = None, False
                else:
                    idle_since = now if idle_since is None else idle_since
                    waited = now - idle_since
                    if waited > WARN_AFTER and not warned:
                        warned = True
                        log.warning("the Dask cluster at %s has had no live worker for %.0f s; "
                                    "%d unit(s) wait", self._address(), waited,
                                    len(pending) + len(futures))
                    if self.no_worker_timeout is not None and waited > self.no_worker_timeout:
                        reason = f"the Dask cluster had no live worker for {waited:.0f} s"
                        if self._wanted is None:
                            lose_all(f"{reason} (at {self._address()}; start "
                                     "workers, or raise no_worker_timeout)")
                            break
                        if recreated:
                            lose_all(f"{reason}, also after it was started anew")
                            break
                        recreated = True
                        log.warning("%s: starting a new LocalCluster", reason)
                        # the units it held go with it: give them out again, first
                        pending[:0] = sorted(futures.values(), key=lambda u: u.index)
                        futures.clear()
                        assigned.clear()
                        since.clear()
                        problem = self._restart_cluster()
                        if problem is not None:
                            lose_all(f"{reason}, and a new one could not be started ({problem})")
                            break
                        idle_since = None
                        continue
                running = self._running() or {}
                # no more units out than idle threads, so that a unit runs as soon as it is
                # given out and a worker's death or restart concerns the unit it runs, not
                # queued ones (Dask gives a task to the least occupied worker: an idle one)
                for addr in self._free_slots(live, running, assigned, now) if pending else []:
                    u = pending.pop(0)
                    fut = self.client.submit(
                        fn, u.payload, key=f"vision2htn-unit-{token}-{u.index}", pure=False,
                        retries=0)
                    futures[fut] = u
                    assigned[fut.key] = addr
                    since[fut.key] = now
                    if not pending:
                        break
                if futures:
                    with contextlib.suppress(TimeoutError):
                        dask_wait(list(futures), timeout=POLL, return_when="FIRST_COMPLETED")
                else:
                    time.sleep(POLL)
                now = time.monotonic()
                seen = self._running()
                if seen is not None:
                    live = self._live_workers()
                    for key, w in seen.items():
                        if key in assigned and assigned[key] != w:
                            # rerun elsewhere after its worker died: its clock starts again
                            assigned[key], since[key] = w, now
                    for fut in futures:
                        if fut.key not in seen and not fut.done():
                            # not running (queued, or its worker is gone and it waits for
                            # another): no running time
                            since[fut.key] = now
                            if assigned[fut.key] not in live:
                                assigned[fut.key] = ""
                running = seen or {}
                for fut in sorted((f for f in futures if f.done()),
                                  key=lambda f: futures[f].index):
                    status = fut.status
                    try:
                        value = fut.result(timeout=FETCH_TIMEOUT) if status == "finished" else None
                        exc = fut.exception(timeout=FETCH_TIMEOUT) if status == "error" else None
                    except TimeoutError:
                        # its result sat on a worker that died before it was fetched: the
                        # scheduler runs it again (it waits like a unit whose worker died)
                        since[fut.key], assigned[fut.key] = now, ""
                        continue
                    u = futures.pop(fut)
                    assigned.pop(fut.key, None)
                    seconds = now - since.pop(fut.key, now)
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
                    # where it runs now: the worker it was given to may be gone
                    worker = running.get(fut.key)
                    seconds = now - since.pop(fut.key)
                    assigned.pop(fut.key)
                    with contextlib.suppress(Exception):
                        fut.cancel(force=True)
                    if worker is not None and worker in self._live_workers():
                        self._restart_worker(worker, now)
                    on_outcome(u, Outcome(OutcomeKind.OVERDUE, seconds=seconds,
                                          message=f"stopped after {seconds:.0f} s"))
        finally:
            if futures:
                with contextlib.suppress(Exception):
                    self.client.cancel(list(futures), force=True)
