"""Experiment grids: every cell runs ``learn`` then ``evaluate``; resumable, crash-safe.

A run folder holds::

    RUN/
      manifest.json          the config digest and the state of every cell (rewritten atomically)
      config.json            the resolved configuration the run was started with
      events.jsonl           one line per finished or failed cell (append + fsync)
      cells/<cell-id>/
        learn/               the learner's run folder (domain.hddl, run.json, attempts/)
        evaluation.jsonl     the evaluation journal (each problem as it completes)
        evaluation.json      the full evaluation
        result.json          the cell's result — written last and atomically: a cell is
                             finished exactly when this file exists
        error.json           the last failure of a cell that could not finish (retried on resume)
      observations.json      one row per finished cell, for the statistics and the report

A finished cell is never redone: ``result.json`` is the only truth, written with
temp + fsync + ``os.replace``, so ``kill -9`` at any instant leaves each cell either finished
or not started; an unfinished cell runs again from the start, and the model replies it already
received come from the reply cache (one cache file per repetition, so repetitions are
independent samples even for APIs without a seed).

>>> from vision2htn.config import load_config
>>> cfg = load_config("study.toml")  # doctest: +SKIP
>>> summary = run_experiment(cfg, "runs/study")  # doctest: +SKIP
>>> summary.done == summary.total  # doctest: +SKIP
True
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import enum
import json
import shutil
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from hddl.files import remove_temporaries

from .config import Cell, DomainSpec, ExperimentConfig
from .evaluation import (
    Evaluation,
    append_line,
    atomic_write_text,
    evaluate,
    problem_files,
)
from .stats import Observation

__all__ = [
    "CellResult",
    "CellStatus",
    "EvaluationDigest",
    "EvaluationRequest",
    "ExperimentError",
    "ExperimentRunner",
    "LearnOutcome",
    "LearnRequest",
    "LearnStatus",
    "Manifest",
    "RunSummary",
    "TransientLearnError",
    "load_cell_results",
    "load_observations",
    "run_experiment",
]

SCHEMA = 1


class ExperimentError(RuntimeError):
    """The run cannot start: a run folder of another configuration, or one in use."""


class LearnStatus(str, enum.Enum):
    #: the learner produced a domain that validates
    VALID = "valid"
    #: it produced a domain that still has errors after the repairs
    INVALID = "invalid"
    #: it produced no domain at all
    NO_DOMAIN = "no-domain"


class CellStatus(str, enum.Enum):
    DONE = "done"
    FAILED = "failed"
    PENDING = "pending"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LearnOutcome(_Model):
    """What the experiment keeps of a learner run."""

    status: LearnStatus
    #: the learned domain, relative to the cell folder (None: no domain)
    domain_file: str | None = None
    attempts: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    cost: float = 0.0
    wall: float = 0.0
    #: the learner's own status (e.g. ``no_hddl``, ``learner_error``)
    learner_status: str = ""
    #: HTTP requests sent (0 when every reply came from the cache)
    requests_sent: int = 0
    message: str = ""


class EvaluationDigest(_Model):
    """The numbers of an evaluation that the tables need."""

    valid: bool
    n_tasks: int | None
    n_methods: int | None
    unused_actions: int = 0
    success: dict[str, float | None]
    solved: dict[str, int] = Field(default_factory=dict)
    counted: dict[str, int] = Field(default_factory=dict)
    statuses: dict[str, int] = Field(default_factory=dict)

    @classmethod
    def of(cls, ev: Evaluation) -> EvaluationDigest:
        statuses: dict[str, int] = {}
        for r in ev.results:
            statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        return cls(valid=ev.domain.valid, n_tasks=ev.domain.n_tasks,
                   n_methods=ev.domain.n_methods, unused_actions=len(ev.domain.unused_actions),
                   success=ev.success, solved={s.level: s.solved for s in ev.sets},
                   counted={s.level: s.counted for s in ev.sets},
                   statuses=dict(sorted(statuses.items())))


class CellResult(_Model):
    """The result of one finished cell (``cells/<id>/result.json``)."""

    schema_version: int = SCHEMA
    cell: Cell
    status: CellStatus = CellStatus.DONE
    learn: LearnOutcome
    evaluation: EvaluationDigest | None
    started: str
    finished: str
    wall: float

    def observation(self) -> Observation:
        ev = self.evaluation
        return Observation(
            domain=self.cell.domain, factors=self.cell.factors(),
            n_tasks=ev.n_tasks if ev else None, n_methods=ev.n_methods if ev else None,
            success=dict(ev.success) if ev else {}, repetition=self.cell.repetition,
            source=self.cell.id, valid=bool(ev and ev.valid),
        )


class ManifestCell(_Model):
    id: str
    status: CellStatus
    attempts: int = 0


class Manifest(_Model):
    schema_version: int = SCHEMA
    name: str
    config_digest: str
    created: str
    updated: str
    total: int
    done: int
    failed: int
    input_tokens: int = 0
    output_tokens: int = 0
    cost: float = 0.0
    cells: list[ManifestCell]


@dataclass(frozen=True, slots=True)
class LearnRequest:
    """Everything a learner needs for one cell."""

    cell: Cell
    spec: DomainSpec
    demos: list[Path]
    tasks: Path | None
    #: True: give the few-shot example (``spec.example`` or the packaged one)
    example: bool
    model: str
    cache: Path | None
    cache_mode: str
    out_dir: Path
    seed: int
    options: dict[str, Any] = field(default_factory=dict)
    #: called with the provider's name before each model request (the grid's rate limit)
    rate_limit: Callable[[str], None] | None = None


@dataclass(frozen=True, slots=True)
class EvaluationRequest:
    cell: Cell
    spec: DomainSpec
    domain_file: Path
    tasks: Path | None
    planner: str
    #: seconds per problem; None: no deadline (``max_nodes`` alone)
    timeout: float | None
    roots: str
    jobs: int | None
    journal: Path
    #: where the planner runs go (``None``: local processes; ``"inline"`` inside a worker)
    executor: str | None = None
    #: the search budget per problem (planner expansions)
    max_nodes: int | None = None
    #: the memory each planner run may add (MiB)
    memory_mb: int | None = None
    #: what ``timeout`` counts (``"wall"`` or ``"cpu"``)
    clock: str = "wall"


Learner = Callable[[LearnRequest], LearnOutcome]
Evaluator = Callable[[EvaluationRequest], Evaluation]


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# ----------------------------------------------------------------------------------------------
# the default learner and evaluator


class TransientLearnError(RuntimeError):
    """The learner could not reach its model (network, quota): the cell is not finished and
    is retried when the experiment runs again."""


def learn_with_vision2htn(req: LearnRequest) -> LearnOutcome:
    """Run :func:`vision2htn.learn` for a cell and keep what the tables need.

    A provider error (network, rate limit, quota) raises :class:`TransientLearnError`, so the
    cell stays unfinished; every other outcome — a valid or invalid domain, no HDDL in the
    reply, a learner that cannot learn — is a finished cell.
    """
    from .learning import DEFAULT_EXAMPLE, learn
    from .learning import LearnStatus as LS

    kwargs: dict[str, Any] = dict(req.options)
    if req.tasks is not None:
        kwargs["tasks"] = req.tasks
    if req.example:
        kwargs["example"] = req.spec.example if req.spec.example is not None else DEFAULT_EXAMPLE
    start = time.perf_counter()
    transport = None
    if req.rate_limit is not None and "transport" not in kwargs:
        from .transport import Transport

        transport = Transport(cache=req.cache, cache_mode=req.cache_mode,
                              rate_limit=req.rate_limit)
        kwargs["transport"] = transport
    try:
        result = learn(req.demos, req.spec.domain, model=req.model, cache=req.cache,
                       cache_mode=req.cache_mode, out_dir=req.out_dir, seed=req.seed, **kwargs)
    finally:
        if transport is not None:
            transport.close()
    wall = time.perf_counter() - start
    if result.status is LS.PROVIDER_ERROR:
        raise TransientLearnError(result.message)
    domain_file: str | None = None
    if result.domain_text:
        target = req.out_dir / "domain.hddl"
        if not target.exists():
            text = result.domain_text
            atomic_write_text(target, text if text.endswith("\n") else text + "\n")
        domain_file = target.relative_to(req.out_dir.parent).as_posix()
    status = (LearnStatus.VALID if result.valid else LearnStatus.INVALID) \
        if domain_file else LearnStatus.NO_DOMAIN
    return LearnOutcome(status=status, domain_file=domain_file, attempts=len(result.attempts),
                        input_tokens=result.usage.input_tokens or 0,
                        output_tokens=result.usage.output_tokens or 0,
                        cost=result.cost_usd or 0.0, wall=wall, learner_status=result.status.value,
                        requests_sent=result.requests_sent, message=result.message)


def evaluate_cell(req: EvaluationRequest) -> Evaluation:
    """Evaluate a cell's learned domain on its domain's problem sets."""
    ev = evaluate(req.domain_file, req.spec.problems, tasks=req.tasks, roots=req.roots,  # type: ignore[arg-type]
                  planner=req.planner, timeout=req.timeout, jobs=req.jobs,  # type: ignore[arg-type]
                  out=req.journal, executor=req.executor, max_nodes=req.max_nodes,
                  memory_mb=req.memory_mb, clock="cpu" if req.clock == "cpu" else "wall")
    return ev


# ----------------------------------------------------------------------------------------------
# progress display


@dataclass(slots=True)
class _Progress:
    total: int
    done: int = 0
    failed: int = 0
    running: int = 0
    input_tokens: int = 0
    output_tokens: int = 0
    cost: float = 0.0
    done_now: int = 0
    started: float = field(default_factory=time.monotonic)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        eta = ""
        remaining = self.total - self.done
        if self.done_now and remaining:
            secs = elapsed / self.done_now * remaining
            eta = f"  eta {_clock(secs)}"
        tokens = f"{_k(self.input_tokens)} in / {_k(self.output_tokens)} out"
        return (f"cells {self.done}/{self.total} done, {self.running} running, "
                f"{self.failed} failed | tokens {tokens} | cost ${self.cost:.2f} | "
                f"{_clock(elapsed)}{eta}")


def _k(n: int) -> str:
    return f"{n / 1000:.1f}k" if n >= 1000 else str(n)


def _clock(secs: float) -> str:
    s = int(secs)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class _Display:
    """One status line on stderr: redrawn in place on a terminal, a line per event otherwise."""

    def __init__(self, progress: _Progress, stream: IO[str] | None, interval: float = 0.5):
        self.progress = progress
        self.stream = stream
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.interval = interval
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> _Display:
        if self.stream is not None and self.tty:
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            self._draw()

    def _draw(self) -> None:
        if self.stream is None:
            return
        with self.progress.lock:
            text = self.progress.line()
        with contextlib.suppress(OSError, ValueError):
            if self.tty:
                self.stream.write("\r\x1b[2K" + text)
            else:
                self.stream.write(text + "\n")
            self.stream.flush()

    def event(self, message: str) -> None:
        if self.stream is None:
            return
        with contextlib.suppress(OSError, ValueError):
            if self.tty:
                self.stream.write("\r\x1b[2K" + message + "\n")
            else:
                self.stream.write(message + "\n")
            self.stream.flush()
        self._draw()

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self._draw()
        if self.tty and self.stream is not None:
            with contextlib.suppress(OSError, ValueError):
                self.stream.write("\n")
                self.stream.flush()


# ----------------------------------------------------------------------------------------------
# the runner


@dataclass(slots=True)
class RunSummary:
    """The state of a run after :func:`run_experiment` returns."""

    run_dir: Path
    total: int
    done: int
    failed: int
    #: cells finished by this invocation
    ran: int
    #: cells already finished before it
    skipped: int
    input_tokens: int
    output_tokens: int
    cost: float
    failures: dict[str, str] = field(default_factory=dict)


def _read_result(path: Path) -> CellResult | None:
    try:
        return CellResult.model_validate_json(path.read_text(encoding="utf-8"))
    except (OSError, ValidationError, ValueError):
        return None


def load_cell_results(run_dir: str | Path) -> list[CellResult]:
    """The finished cells of a run folder, in cell-id order."""
    cells = Path(run_dir) / "cells"
    out: list[CellResult] = []
    if not cells.is_dir():
        return out
    for d in sorted(cells.iterdir()):
        r = _read_result(d / "result.json")
        if r is not None:
            out.append(r)
    return out


def load_observations(run_dir: str | Path) -> list[Observation]:
    """The observations of a run folder: of an experiment (``cells/``), or of ``evaluate-dir``
    (``observations.json``)."""
    root = Path(run_dir)
    results = load_cell_results(root)
    if results:
        return [r.observation() for r in results]
    obs_file = root / "observations.json"
    if obs_file.is_file():
        data = json.loads(obs_file.read_text(encoding="utf-8"))
        return [Observation.model_validate(x) for x in data]
    return []


@contextlib.contextmanager
def _run_lock(run_dir: Path) -> Iterator[None]:
    """An exclusive lock on the run folder (released by the OS when the process dies)."""
    path = run_dir / ".lock"
    f = open(path, "a+")  # noqa: SIM115 - held for the whole run
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock
            yield
            return
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ExperimentError(f"{run_dir}: another experiment process is using this run "
                                  "folder") from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    finally:
        f.close()


class ExperimentRunner:
    """Runs the cells of a configuration in a run folder, skipping finished ones.

    ``learner`` and ``evaluator`` default to :func:`vision2htn.learn` and
    :func:`vision2htn.evaluate`; tests and custom studies can pass their own.
    """

    def __init__(self, config: ExperimentConfig, run_dir: str | Path, *,
                 learner: Learner | None = None, evaluator: Evaluator | None = None,
                 stream: IO[str] | None = None, only: Sequence[str] | None = None,
                 executor: Any = None, scheduler: str | None = None,
                 client: Any = None) -> None:
        self.config = config
        #: where the cells run: ``None``/``"local"`` (threads here, each cell's planner runs
        #: in local processes) or ``"dask"`` / an executor (each cell one unit on a worker)
        self.executor = executor
        self.scheduler = scheduler
        self.client = client
        #: inside a worker: how a cell evaluates (``"inline"``) and the shared rate limit
        self._inner_executor: str | None = None
        self._rate_limit: Callable[[str], None] | None = None
        if config.concurrency.requests_per_minute:
            from .ratelimit import RateLimit

            self._rate_limit = RateLimit(config.concurrency.requests_per_minute)
        self.run_dir = Path(run_dir)
        self.learner = learner or learn_with_vision2htn
        self.evaluator = evaluator or evaluate_cell
        self.stream = stream
        self.only = set(only) if only else None
        self._model_sem = threading.Semaphore(config.concurrency.model_calls)
        self._plan_sem = threading.Semaphore(config.concurrency.planning)
        self._manifest_lock = threading.Lock()
        self._attempts: dict[str, int] = {}
        self._created = _now()

    # -- paths
    def cell_dir(self, cell: Cell) -> Path:
        return self.run_dir / "cells" / cell.id

    def cache_path(self, cell: Cell) -> Path | None:
        if self.config.cache_mode == "off":
            return None
        base = self.config.cache or (self.run_dir / "cache.sqlite")
        return base.with_name(f"{base.stem}-r{cell.repetition}{base.suffix or '.sqlite'}")

    # -- bookkeeping
    def _check_manifest(self) -> None:
        path = self.run_dir / "manifest.json"
        if not path.exists():
            return
        try:
            m = Manifest.model_validate_json(path.read_text(encoding="utf-8"))
        except (ValidationError, ValueError):
            return  # rebuilt from the cell results below
        self._created = m.created
        if m.config_digest != self.config.digest():
            raise ExperimentError(
                f"{self.run_dir} holds a run of a different configuration (digest "
                f"{m.config_digest[:12]}, now {self.config.digest()[:12]}); use a new run folder"
            )
        self._attempts = {c.id: c.attempts for c in m.cells}

    def _write_manifest(self, cells: Sequence[Cell], results: dict[str, CellResult],
                        failures: dict[str, str]) -> None:
        with self._manifest_lock:
            entries = []
            for c in cells:
                status = (CellStatus.DONE if c.id in results else
                          CellStatus.FAILED if c.id in failures else CellStatus.PENDING)
                entries.append(ManifestCell(id=c.id, status=status,
                                            attempts=self._attempts.get(c.id, 0)))
            done = list(results.values())
            m = Manifest(name=self.config.name, config_digest=self.config.digest(),
                         created=self._created, updated=_now(), total=len(cells),
                         done=len(done), failed=len(failures),
                         input_tokens=sum(r.learn.input_tokens for r in done),
                         output_tokens=sum(r.learn.output_tokens for r in done),
                         cost=sum(r.learn.cost for r in done), cells=entries)
            atomic_write_text(self.run_dir / "manifest.json", m.model_dump_json(indent=1) + "\n")

    # -- one cell
    def _run_cell(self, cell: Cell, progress: _Progress) -> CellResult:
        spec = self.config.domain(cell.domain)
        cdir = self.cell_dir(cell)
        learn_dir = cdir / "learn"
        if learn_dir.exists():
            # an unfinished earlier attempt; its replies are in the cache
            shutil.rmtree(learn_dir)
        learn_dir.mkdir(parents=True, exist_ok=True)
        started = _now()
        t0 = time.perf_counter()
        req = LearnRequest(
            cell=cell, spec=spec, demos=spec.demo_paths(cell.visual),
            tasks=spec.tasks if cell.tasks == "withTask" else None,
            example=cell.example == "withExample", model=cell.model_spec,
            cache=self.cache_path(cell), cache_mode=self.config.cache_mode, out_dir=learn_dir,
            seed=cell.repetition, options=self.config.learn.kwargs(),
            rate_limit=self._rate_limit,
        )
        with self._model_sem:
            outcome = self.learner(req)
        with progress.lock:
            progress.input_tokens += outcome.input_tokens
            progress.output_tokens += outcome.output_tokens
            progress.cost += outcome.cost
        digest: EvaluationDigest | None = None
        if outcome.domain_file is not None:
            ereq = EvaluationRequest(
                cell=cell, spec=spec, domain_file=cdir / outcome.domain_file,
                tasks=spec.tasks if cell.tasks == "withTask" else None,
                planner=self.config.evaluation.planner, timeout=self.config.evaluation.deadline,
                roots=self.config.evaluation.roots, jobs=self.config.evaluation.jobs,
                journal=cdir / "evaluation.jsonl", executor=self._inner_executor,
                max_nodes=self.config.evaluation.max_nodes,
                memory_mb=self.config.evaluation.memory_mb,
                clock=self.config.evaluation.clock,
            )
            with self._plan_sem:
                ev = self.evaluator(ereq)
            ev.write(cdir / "evaluation.json")
            digest = EvaluationDigest.of(ev)
        else:
            # no domain: it solves nothing
            levels = list(problem_files(spec.problems))  # type: ignore[arg-type]
            digest = EvaluationDigest(valid=False, n_tasks=None, n_methods=None,
                                      success={lv: 0.0 for lv in levels})
        result = CellResult(cell=cell, learn=outcome, evaluation=digest, started=started,
                            finished=_now(), wall=time.perf_counter() - t0)
        # the commit point of the cell
        atomic_write_text(cdir / "result.json", result.model_dump_json(indent=1) + "\n")
        with contextlib.suppress(FileNotFoundError):
            (cdir / "error.json").unlink()
        return result

    # -- where the cells run
    def _cluster_executor(self) -> Any:
        """The Dask executor the cells go to, or ``None`` to run them in threads here."""
        from .executors import Executor, ExecutorError, get_executor

        if self.executor in (None, "local") and self.scheduler is None and self.client is None:
            return None
        if isinstance(self.executor, Executor):
            return self.executor
        try:
            return get_executor(self.executor or "dask", workers=self.config.concurrency.cells,
                                scheduler=self.scheduler, client=self.client)
        except ExecutorError as exc:
            raise ExperimentError(str(exc)) from None

    def _run_in_threads(self, todo: Sequence[Cell], progress: _Progress,
                        finished: Callable[[Cell, CellResult, _Display], None],
                        failed: Callable[[Cell, str, str, _Display], None]) -> None:
        def work(cell: Cell) -> CellResult:
            with progress.lock:
                progress.running += 1
                self._attempts[cell.id] = self._attempts.get(cell.id, 0) + 1
            try:
                return self._run_cell(cell, progress)
            finally:
                with progress.lock:
                    progress.running -= 1

        with _Display(progress, self.stream) as display, \
                ThreadPoolExecutor(max_workers=self.config.concurrency.cells,
                                   thread_name_prefix="cell") as pool:
            futures: dict[Future[CellResult], Cell] = {pool.submit(work, c): c for c in todo}
            try:
                for fut in as_completed(futures):
                    cell = futures[fut]
                    exc = fut.exception()
                    if exc is None:
                        finished(cell, fut.result(), display)
                    else:
                        failed(cell, f"{type(exc).__name__}: {exc}",
                               "".join(traceback.format_exception(exc)), display)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise

    def _run_on_cluster(self, ex: Any, todo: Sequence[Cell], progress: _Progress,
                        display: _Display,
                        finished: Callable[[Cell, CellResult, _Display], None],
                        failed: Callable[[Cell, str, str, _Display], None]) -> None:
        import math
        import os

        from .executors import Outcome, OutcomeKind, Unit

        if not todo:
            return
        client = getattr(ex, "client", None)
        if client is not None:
            seen = client.run(os.path.isdir, str(self.run_dir.resolve()))
            blind = sorted(w for w, ok in seen.items() if not ok)
            if blind:
                raise ExperimentError(
                    f"the Dask workers {', '.join(blind)} cannot see the run folder "
                    f"{self.run_dir.resolve()}: on a cluster it must be on a filesystem that "
                    "the workers share (as must the reply cache)")
        rate = None
        if self.config.concurrency.requests_per_minute:
            from .ratelimit import DaskRateLimit

            rate = DaskRateLimit(self.config.concurrency.requests_per_minute,
                                 name=f"vision2htn-{self.config.digest()[:12]}")
            if client is not None:
                rate.prime(client)
        units = []
        for i, cell in enumerate(todo):
            self._attempts[cell.id] = self._attempts.get(cell.id, 0) + 1
            units.append(Unit(i, CellWork(self.config, self.run_dir.resolve(), cell,
                                          self.learner, self.evaluator, rate,
                                          self._attempts[cell.id]), math.inf))
        with progress.lock:
            progress.running = min(len(units), self.config.concurrency.cells)

        def on(unit: Unit[CellWork], out: Outcome[CellResult]) -> None:
            cell = unit.payload.cell
            with progress.lock:
                left = len(units) - progress.done_now - progress.failed - 1
                progress.running = max(0, min(left, self.config.concurrency.cells))
            if out.kind is OutcomeKind.DONE and out.value is not None:
                finished(cell, out.value, display)
            else:
                failed(cell, out.message or out.kind.value, "", display)

        ex.run(run_cell_work, units, on)

    # -- the whole grid
    def run(self) -> RunSummary:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        with _run_lock(self.run_dir):
            return self._run()

    def _check_learn_options(self) -> None:
        if self.learner is not learn_with_vision2htn:
            return
        import inspect

        from .learning import learn
        from .learning.options import LearnOptions

        params = inspect.signature(learn).parameters
        known = {n for n, p in params.items() if p.kind is not p.VAR_KEYWORD}
        known |= set(LearnOptions.flat_names())
        unknown = sorted(set(self.config.learn.kwargs()) - known)
        if unknown:
            raise ExperimentError(f"[learn]: unknown option(s) {', '.join(unknown)} "
                                  f"(vision2htn.learn takes {', '.join(sorted(known))})")

    def _run(self) -> RunSummary:
        self._check_learn_options()
        self._check_manifest()
        _remove_stale_temporaries(self.run_dir)
        cells = self.config.cells()
        atomic_write_text(self.run_dir / "config.json",
                          self.config.model_dump_json(indent=1) + "\n")
        results: dict[str, CellResult] = {}
        for c in cells:
            r = _read_result(self.cell_dir(c) / "result.json")
            if r is not None and r.cell == c:
                results[c.id] = r
        skipped = len(results)
        todo = [c for c in cells if c.id not in results
                and (self.only is None or c.id in self.only)]
        failures: dict[str, str] = {}
        progress = _Progress(total=len(cells), done=len(results),
                             input_tokens=sum(r.learn.input_tokens for r in results.values()),
                             output_tokens=sum(r.learn.output_tokens for r in results.values()),
                             cost=sum(r.learn.cost for r in results.values()))
        self._write_manifest(cells, results, failures)
        events = self.run_dir / "events.jsonl"

        def finished(cell: Cell, res: CellResult, display: _Display) -> None:
            results[cell.id] = res
            with progress.lock:
                progress.done += 1
                progress.done_now += 1
            append_line(events, json.dumps({"time": _now(), "cell": cell.id,
                                            "event": "done", "wall": res.wall}))
            display.event(f"done   {cell.id} ({_cell_brief(res)})")
            self._write_manifest(cells, results, failures)

        def failed(cell: Cell, msg: str, tb: str, display: _Display) -> None:
            failures[cell.id] = msg
            with progress.lock:
                progress.failed += 1
            cdir = self.cell_dir(cell)
            atomic_write_text(cdir / "error.json", json.dumps(
                {"time": _now(), "cell": cell.id, "error": msg, "traceback": tb},
                indent=1) + "\n")
            append_line(events, json.dumps({"time": _now(), "cell": cell.id,
                                            "event": "failed", "error": msg}))
            display.event(f"FAILED {cell.id}: {msg}")
            self._write_manifest(cells, results, failures)

        ex = self._cluster_executor()
        if ex is not None:
            try:
                with _Display(progress, self.stream) as display:
                    display.event(f"cells on {ex.describe()}")
                    self._run_on_cluster(ex, todo, progress, display, finished, failed)
            finally:
                if ex is not self.executor:
                    ex.close()
        else:
            self._run_in_threads(todo, progress, finished, failed)
        done_results = [results[c.id] for c in cells if c.id in results]
        atomic_write_text(self.run_dir / "observations.json", json.dumps(
            [r.observation().model_dump(mode="json") for r in done_results], indent=1) + "\n")
        self._write_manifest(cells, results, failures)
        return RunSummary(
            run_dir=self.run_dir, total=len(cells), done=len(results), failed=len(failures),
            ran=len(results) - skipped, skipped=skipped,
            input_tokens=sum(r.learn.input_tokens for r in done_results),
            output_tokens=sum(r.learn.output_tokens for r in done_results),
            cost=sum(r.learn.cost for r in done_results), failures=failures,
        )


def run_cell_work(work: CellWork) -> CellResult:
    """One experiment cell on a worker: learn, then evaluate in this process (a worker may not
    start processes of its own), writing into the shared run folder; the result goes back to
    the client, which books it."""
    runner = ExperimentRunner(work.config, work.run_dir, learner=work.learner,
                              evaluator=work.evaluator)
    runner._inner_executor = "inline"
    runner._rate_limit = work.rate_limit
    runner._attempts[work.cell.id] = work.attempt
    return runner._run_cell(work.cell, _Progress(total=1))


@dataclass(frozen=True, slots=True)
class CellWork:
    """What a worker needs for one cell (picklable: learner and evaluator are module-level
    functions)."""

    config: ExperimentConfig
    run_dir: Path
    cell: Cell
    learner: Learner
    evaluator: Evaluator
    rate_limit: Callable[[str], None] | None
    attempt: int


def _remove_stale_temporaries(run_dir: Path) -> None:
    """Temporary files of atomic writes that a killed process left behind (we hold the lock,
    so no other process is writing them)."""
    remove_temporaries(run_dir)


def _cell_brief(r: CellResult) -> str:
    ev = r.evaluation
    if ev is None:
        return r.learn.status.value
    rates = " ".join(f"{lv[0]}={'-' if v is None else f'{100 * v:.0f}%'}"
                     for lv, v in ev.success.items())
    return f"{r.learn.status.value}, {ev.n_tasks} tasks, {ev.n_methods} methods, {rates}"


def run_experiment(config: ExperimentConfig, run_dir: str | Path, *,
                   learner: Learner | None = None, evaluator: Evaluator | None = None,
                   stream: IO[str] | None = sys.stderr,
                   only: Sequence[str] | None = None, executor: Any = None,
                   scheduler: str | None = None, client: Any = None) -> RunSummary:
    """Run (or resume) an experiment in ``run_dir``; see :class:`ExperimentRunner`.

    ``executor="dask"`` (or ``scheduler="tcp://HOST:PORT"``, or a ``distributed.Client`` as
    ``client``) runs each cell as one unit on a Dask cluster; the run folder and the reply
    cache must then be on a filesystem the workers share.
    """
    return ExperimentRunner(config, run_dir, learner=learner, evaluator=evaluator,
                            stream=stream, only=only, executor=executor, scheduler=scheduler,
                            client=client).run()

